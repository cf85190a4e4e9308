"""What the correction UI does, as plain functions over the store (no Gradio in here).

Every function takes the store and the server-resolved :class:`SessionUser`, checks that the
user may open the video (residents only their assignments, in their lane), and either
returns a :class:`FrameView` or saves one change through
:func:`labeltool.store.labels.save_label` with the version the editor loaded:

- someone saved in between → :class:`~labeltool.store.labels.EditConflict` (nothing written;
  ``exc.current`` is the stored label to show);
- bad input (a click outside the frame, a mask of the wrong size, nothing to accept) →
  :class:`ActionError` with a message naming the fix, raised before anything is written;
- a change that changes nothing (e.g. a repeated paint event) writes nothing.

A tip that lies outside its mask is saved but flagged (``flags["tip_outside_mask"]``) and
reported in :attr:`EditResult.warnings`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from labeltool.curate.frames import (
    FrameCache,
    FrameView,
    current_record,
    current_records,
    load_view,
)
from labeltool.curate.users import SessionUser, open_frame
from labeltool.masks import empty_rle
from labeltool.record import HUMAN_SOURCE, NO_SOURCE, OCCLUDED, TOOLS, LabelRecord, LabelStatus, check_tool
from labeltool.store import Store, StoreError
from labeltool.store.labels import EditConflict, save_label


class ActionError(StoreError):
    """Input the annotator can fix; nothing was written."""


__all__ = [
    "ActionError", "EditResult", "FrameCache", "FrameView", "current_record", "load_view", "mark_absent",
    "refine_with_points", "save_mask", "set_frame_status", "set_status", "set_tip", "swap_tools",
]


@dataclass(frozen=True)
class EditResult:
    """The outcome of one saved change (possibly for both tools)."""

    records: dict[str, LabelRecord]
    changed: bool
    message: str
    warnings: list[str] = field(default_factory=list)


# -- one-label changes ----------------------------------------------------------------------
def _finalize(record: LabelRecord) -> tuple[LabelRecord, list[str]]:
    """Recompute the tip-outside-mask flag; returns the record and any warning."""
    flags = dict(record.flags)
    warnings = []
    inside = record.tip_in_mask
    if inside is False and not record.is_empty:
        flags["tip_outside_mask"] = True
        warnings.append(f"the {record.tool} tip is outside its mask: move the tip onto the tool or fix the mask")
    else:
        flags.pop("tip_outside_mask", None)
    return record.with_changes(flags=flags), warnings


def _same(a: LabelRecord, b: LabelRecord) -> bool:
    return (
        a.rle["counts"] == b.rle["counts"] and a.tip_xy == b.tip_xy and a.status == b.status
        and a.visible == b.visible and a.flags == b.flags and a.source == b.source
    )


def _human_edit(current: LabelRecord, **changes: Any) -> LabelRecord:
    """A person's correction: status corrected, source human, proposer remembered."""
    flags = dict(changes.pop("flags", current.flags))
    if current.source not in (HUMAN_SOURCE, NO_SOURCE) and "proposal_source" not in flags:
        flags["proposal_source"] = current.source
    return current.with_changes(status=LabelStatus.CORRECTED, source=HUMAN_SOURCE, score=None, flags=flags, **changes)


def shown(current: LabelRecord, has_content: bool) -> bool:
    """``visible`` after an edit: the tool has a mask or tip, and nobody said it is occluded."""
    return bool(has_content) and not current.occluded


def _with_flag(flags: Mapping[str, Any], key: str, on: bool) -> dict[str, Any]:
    out = {k: v for k, v in flags.items() if k != key}
    if on:
        out[key] = True
    return out


def _write(
    store: Store,
    user: SessionUser,
    video_id: int,
    frame_index: int,
    expected: Mapping[str, int],
    change: Callable[[dict[str, LabelRecord]], dict[str, LabelRecord]],
    action: str | Callable[[], str],
) -> EditResult:
    """Load the current labels, check versions, apply ``change``, save what differs.

    ``action`` names the revisions; a callable is asked after ``change`` ran (a toggle).
    """

    def _tx(session: Session) -> EditResult:
        frame, _video_lane, lane = open_frame(session, user, video_id, int(frame_index))
        current = current_records(session, frame, lane)
        for tool, version in expected.items():
            if current[tool].version != int(version):
                raise EditConflict(current[tool], int(version))
        proposed = change(current)
        name = action() if callable(action) else action
        saved, warnings, changed = dict(current), [], False
        for tool, record in proposed.items():
            if record is current[tool]:  # the action changes nothing (e.g. the editor echoing its layer)
                continue
            record, warn = _finalize(record)
            warnings += warn
            if _same(record, current[tool]):
                continue
            saved[tool] = save_label(
                session, record, frame_id=frame.id, expected_version=current[tool].version,
                user_id=user.id, action=name, lane=lane,
            )
            changed = True
        return EditResult(records=saved, changed=changed, message="", warnings=warnings)

    return store.write(_tx)


def _one(tool: str, fn: Callable[[LabelRecord], LabelRecord]) -> Callable[[dict[str, LabelRecord]], dict[str, LabelRecord]]:
    return lambda cur: {tool: fn(cur[tool])}


def _describe(result: EditResult, what: str) -> EditResult:
    if not result.changed:
        return EditResult(result.records, False, f"{what}: nothing changed", result.warnings)
    versions = ", ".join(f"{t} v{r.version}" for t, r in result.records.items())
    return EditResult(result.records, True, f"{what} · saved ({versions})", result.warnings)


def save_mask(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, expected_version: int,
    mask: np.ndarray, *, action: str = "edit",
) -> EditResult:
    """Replace one tool's mask (brush/eraser result or a refinement)."""
    check_tool(tool, ActionError)
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ActionError(f"the mask must be a 2-D image, got shape {mask.shape}; reload the frame")

    def change(cur: LabelRecord) -> LabelRecord:
        if mask.shape != cur.size_hw:
            raise ActionError(
                f"the edited mask is {mask.shape[1]}x{mask.shape[0]} but the frame is "
                f"{cur.size_hw[1]}x{cur.size_hw[0]}; reload the frame and edit again"
            )
        if np.array_equal(mask.astype(bool), cur.mask):
            return cur
        return _human_edit(cur, mask=mask.astype(bool), visible=shown(cur, mask.any()))

    result = _write(store, user, video_id, frame_index, {tool: expected_version}, _one(tool, change), action)
    return _describe(result, f"{tool} mask")


def set_tip(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, expected_version: int,
    tip_xy: tuple[float, float] | None,
) -> EditResult:
    """Set (or clear, with ``None``) one tool's tip pixel."""
    check_tool(tool, ActionError)
    tip = None
    if tip_xy is not None:
        tip = (float(tip_xy[0]), float(tip_xy[1]))

    def change(cur: LabelRecord) -> LabelRecord:
        if tip is not None:
            h, w = cur.size_hw
            if not (np.isfinite(tip[0]) and np.isfinite(tip[1]) and 0 <= tip[0] < w and 0 <= tip[1] < h):
                raise ActionError(
                    f"the click at ({tip[0]:.0f}, {tip[1]:.0f}) is outside the {w}x{h} frame; click inside the image")
        if cur.tip_xy == tip:
            return cur
        return _human_edit(cur, tip_xy=tip, visible=shown(cur, tip is not None or not cur.is_empty))

    result = _write(store, user, video_id, frame_index, {tool: expected_version}, _one(tool, change), "tip")
    return _describe(result, f"{tool} tip")


def mark_absent(store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, expected_version: int) -> EditResult:
    """The tool is not in the frame: empty mask, no tip, status absent."""
    check_tool(tool, ActionError)

    def change(cur: LabelRecord) -> LabelRecord:
        flags = {k: v for k, v in cur.flags.items() if k not in ("tip_outside_mask", OCCLUDED)}
        if cur.source not in (HUMAN_SOURCE, NO_SOURCE):
            flags.setdefault("proposal_source", cur.source)
        return cur.with_changes(
            rle=empty_rle(cur.size_hw), tip_xy=None, visible=False, status=LabelStatus.ABSENT,
            source=HUMAN_SOURCE, score=None, flags=flags,
        )

    result = _write(store, user, video_id, frame_index, {tool: expected_version}, _one(tool, change), "absent")
    return _describe(result, f"{tool} absent")


def _decide(cur: LabelRecord, status: LabelStatus) -> LabelRecord:
    if status is LabelStatus.ACCEPTED and cur.is_empty and not cur.occluded:
        # Accepting "no mask" confirms the tool is not in the frame (an occluded tool is there, hidden).
        if cur.status is LabelStatus.ABSENT:
            return cur
        flags = {k: v for k, v in cur.flags.items() if k != "tip_outside_mask"}
        return cur.with_changes(status=LabelStatus.ABSENT, tip_xy=None, visible=False, source=HUMAN_SOURCE,
                                score=None, flags=flags)
    return cur.with_changes(status=status)


def set_status(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, expected_version: int, status: str,
) -> EditResult:
    """Accept or reject one tool's label (accepting an empty mask records the tool as absent)."""
    check_tool(tool, ActionError)
    st = LabelStatus(status)
    if st not in (LabelStatus.ACCEPTED, LabelStatus.REJECTED):
        raise ActionError(f"status must be accepted or rejected, got {status!r}")
    action = "accept" if st is LabelStatus.ACCEPTED else "reject"
    result = _write(store, user, video_id, frame_index, {tool: expected_version}, _one(tool, lambda c: _decide(c, st)), action)
    return _describe(result, f"{tool} {st.value}")


def set_frame_status(
    store: Store, user: SessionUser, video_id: int, frame_index: int, versions: Mapping[str, int], status: str,
) -> EditResult:
    """Accept or reject both tools of a frame in one transaction (absent tools stay absent)."""
    st = LabelStatus(status)
    if st not in (LabelStatus.ACCEPTED, LabelStatus.REJECTED):
        raise ActionError(f"status must be accepted or rejected, got {status!r}")

    def change(cur: dict[str, LabelRecord]) -> dict[str, LabelRecord]:
        out = {}
        for tool in TOOLS:
            rec = cur[tool]
            if rec.status is LabelStatus.ABSENT:
                continue
            out[tool] = _decide(rec, st)
        return out

    action = "accept-frame" if st is LabelStatus.ACCEPTED else "reject-frame"
    result = _write(store, user, video_id, frame_index, check_versions(versions), change, action)
    return _describe(result, f"frame {st.value}")


def check_versions(versions: Mapping[str, int]) -> dict[str, int]:
    missing = [t for t in TOOLS if t not in versions]
    if missing:
        raise ActionError(f"the page did not say which label versions it shows ({missing}); reload the frame")
    return {t: int(versions[t]) for t in TOOLS}


def swap_tools(store: Store, user: SessionUser, video_id: int, frame_index: int, versions: Mapping[str, int]) -> EditResult:
    """Swap the left and right labels of a frame (masks, tips, visibility)."""

    def change(cur: dict[str, LabelRecord]) -> dict[str, LabelRecord]:
        left, right = cur["left"], cur["right"]
        if left.is_empty and right.is_empty and left.tip_xy is None and right.tip_xy is None:
            raise ActionError("neither tool has a mask or tip in this frame; there is nothing to swap")
        return {
            "left": _human_edit(left, rle=right.rle, tip_xy=right.tip_xy, visible=right.visible,
                                flags=_with_flag(left.flags, OCCLUDED, right.occluded)),
            "right": _human_edit(right, rle=left.rle, tip_xy=left.tip_xy, visible=left.visible,
                                 flags=_with_flag(right.flags, OCCLUDED, left.occluded)),
        }

    result = _write(store, user, video_id, frame_index, check_versions(versions), change, "swap")
    return _describe(result, "left/right swap")


def refine_with_points(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, expected_version: int,
    points: Sequence[tuple[float, float, int]], *, refiner: Any = None,
) -> EditResult:
    """Refine one tool's mask from positive (label 1) and negative (label 0) clicks."""
    from labeltool.refine import GrabCutRefiner, RefineError

    check_tool(tool, ActionError)
    view = load_view(store, user, video_id, frame_index)
    cur = view.labels[tool]
    if cur.version != int(expected_version):
        raise EditConflict(cur, int(expected_version))
    pos = [(float(x), float(y)) for x, y, lab in points if lab]
    neg = [(float(x), float(y)) for x, y, lab in points if not lab]
    refiner = refiner or GrabCutRefiner()
    other = view.labels["right" if tool == "left" else "left"].mask
    try:
        mask = refiner.refine(view.rgb, cur.mask, pos, neg, exclude=other, key=view.frame_id)
    except RefineError as exc:
        raise ActionError(str(exc)) from None
    result = save_mask(store, user, video_id, frame_index, tool, expected_version, mask, action="refine")
    message = result.message.replace("mask", f"mask refined ({refiner.name})", 1)
    return EditResult(result.records, result.changed, message, result.warnings)
