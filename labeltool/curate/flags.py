"""The flags a person sets beside the mask and tip: a *difficult* frame and an *occluded* tool.

- **difficult** (per frame, ``flags["difficult"]`` on both tools' labels of the lane, set in one
  transaction): the frame is hard to label (blur, smoke, the tools crossing). It is still
  labelled and exported, but listed in the export manifest and left out of the 3D metrics
  (``labeltool evaluate``) and of inter-annotator agreement unless asked for
  (``--include-difficult``). It is a property of the frame, not a correction: the labels keep
  their status, and a later proposal replacing a still-proposed label keeps the flag.
- **occluded** (per tool, ``flags["occluded"]`` with ``visible=False``): the tool is in the scene
  but hidden (behind tissue, the other tool, out of focus), distinct from **absent** (not in
  the scene). Its tip is not visible (COCO / YOLO-pose keypoint visibility 1, or 0 without a
  tip), its mask may be partial or empty. It is a correction (status ``corrected``); accepting
  an occluded tool with an empty mask keeps it occluded (it does not become absent), and
  marking it absent drops the flag.

Both are saved at once with their history (``revisions``), undone and redone like any edit.
"""

from __future__ import annotations

from collections.abc import Mapping

from labeltool.curate.actions import (
    ActionError,
    EditResult,
    _describe,
    _human_edit,
    _one,
    _write,
    check_versions,
)
from labeltool.curate.users import SessionUser
from labeltool.record import DIFFICULT, OCCLUDED, TOOLS, LabelRecord, LabelStatus, check_tool, frame_difficult
from labeltool.store import Store

__all__ = ["set_difficult", "set_occluded", "with_difficult"]


def with_difficult(record: LabelRecord, difficult: bool) -> LabelRecord:
    """The label with the frame's difficult flag set or cleared (nothing else changes)."""
    flags = {k: v for k, v in record.flags.items() if k != DIFFICULT}
    if difficult:
        flags[DIFFICULT] = True
    return record.with_changes(flags=flags)


def set_difficult(
    store: Store, user: SessionUser, video_id: int, frame_index: int, versions: Mapping[str, int],
    difficult: bool | None = None,
) -> EditResult:
    """Flag (or unflag) the frame difficult: both tools' labels, one transaction, one undo step.

    ``difficult=None`` toggles the flag the frame has now.
    """
    chosen: dict[str, bool] = {}

    def change(cur: dict[str, LabelRecord]) -> dict[str, LabelRecord]:
        chosen["on"] = not frame_difficult(cur.values()) if difficult is None else bool(difficult)
        return {tool: with_difficult(cur[tool], chosen["on"]) for tool in TOOLS}

    # The revision names what was done; both tools' revisions share it (one undo step).
    result = _write(store, user, video_id, frame_index, check_versions(versions), change,
                    lambda: "difficult" if chosen["on"] else "not-difficult")
    return _describe(result, "frame difficult" if chosen["on"] else "frame not difficult")


def set_occluded(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, expected_version: int,
    occluded: bool | None = None,
) -> EditResult:
    """Mark one tool occluded (in the scene, hidden: tip not visible) or visible again
    (``occluded=None`` toggles)."""
    check_tool(tool, ActionError)
    chosen: dict[str, bool] = {}

    def change(cur: LabelRecord) -> LabelRecord:
        on = chosen["on"] = not cur.occluded if occluded is None else bool(occluded)
        if cur.occluded == on:
            return cur
        flags = {k: v for k, v in cur.flags.items() if k != OCCLUDED}
        if on:
            return _human_edit(cur, visible=False, flags={**flags, OCCLUDED: True})
        visible = not cur.is_empty or cur.tip_xy is not None
        if cur.status is LabelStatus.ABSENT:
            raise ActionError(f"the {tool} tool is marked absent, not occluded; paint it or set its tip instead")
        return _human_edit(cur, visible=visible, flags=flags)

    result = _write(store, user, video_id, frame_index, {tool: expected_version}, _one(tool, change),
                    lambda: "occluded" if chosen["on"] else "not-occluded")
    return _describe(result, f"{tool} occluded" if chosen["on"] else f"{tool} not occluded")
