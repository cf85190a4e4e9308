"""Undo and redo from the revision history, so they survive a reload and a restart.

The undo and redo stacks of a label are replayed from its append-only
:class:`~labeltool.store.models.Revision` rows, oldest first:

- a person's change (edit, tip, accept, ...) is pushed on the undo stack and clears redo;
- an ``undo`` revision moves the top of the undo stack to the redo stack;
- a ``redo`` revision moves it back;
- a machine proposal is a barrier: nothing before it can be undone from the UI.

Undo on a frame reverts the newest change of either tool (restoring its ``before``
payload, as a new ``undo`` revision); changes made together (a swap, a whole-frame accept, the difficult flag)
are undone together. Only your own changes can be undone. The usual version check applies:
if the label moved on since the page loaded it, the undo is refused as an edit conflict.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from sqlalchemy.orm import Session

from labeltool.curate.actions import ActionError, EditResult, check_versions, current_record
from labeltool.curate.users import SessionUser, open_frame
from labeltool.masks import empty_rle
from labeltool.record import NO_SOURCE, TOOLS, LabelRecord, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import EditConflict, get_label_row, revisions_for, save_label
from labeltool.store.users import user_name

if TYPE_CHECKING:
    from labeltool.store.models import Revision

GROUPED_ACTIONS = frozenset({"swap", "accept-frame", "reject-frame", "difficult", "not-difficult"})
BARRIER_ACTIONS = frozenset({"propose"})


@dataclass
class Stacks:
    """Undo stack (revisions) and redo stack (``(revision, id of the undo that moved it)``)."""

    undo: list[Revision] = field(default_factory=list)
    redo: list[tuple[Revision, int]] = field(default_factory=list)


def replay(revisions: list[Revision]) -> Stacks:
    """Rebuild the stacks of one label from its revisions (oldest first)."""
    st = Stacks()
    for rev in sorted(revisions, key=lambda r: r.version):
        if rev.action == "undo":
            if st.undo:
                st.redo.append((st.undo.pop(), rev.id))
        elif rev.action == "redo":
            if st.redo:
                st.undo.append(st.redo.pop()[0])
        elif rev.action in BARRIER_ACTIONS:
            st.undo.clear()
            st.redo.clear()
        else:
            st.undo.append(rev)
            st.redo.clear()
    return st


def _restore(payload: dict | None, template: LabelRecord) -> LabelRecord:
    if payload is None:  # the label did not exist before: back to an empty, unreviewed label
        return template.with_changes(
            rle=empty_rle(template.size_hw), tip_xy=None, visible=False, status=LabelStatus.PROPOSED,
            source=NO_SOURCE, score=None, flags={},
        )
    return LabelRecord.from_payload(payload)


def _user_name(session: Session, user_id: int | None) -> str:
    return user_name(session, user_id) or "a proposer"


def _step(
    store: Store, user: SessionUser, video_id: int, frame_index: int, versions: Mapping[str, int], *, redo: bool,
) -> EditResult:
    expected = check_versions(versions)
    verb = "redo" if redo else "undo"

    def _tx(session: Session) -> EditResult:
        frame, _video_lane, lane = open_frame(session, user, video_id, int(frame_index))
        stacks: dict[str, Stacks] = {}
        for tool in TOOLS:
            row = get_label_row(session, frame.id, tool, lane)
            stacks[tool] = replay(revisions_for(session, row.id)) if row is not None else Stacks()
        if redo:
            tops = {t: s.redo[-1] for t, s in stacks.items() if s.redo}
            if not tops:
                raise ActionError("nothing to redo on this frame")
            first = max(tops, key=lambda t: tops[t][1])
            chosen = {first: tops[first][0]}
            other = next((t for t in tops if t != first), None)
            if other and chosen[first].action in GROUPED_ACTIONS and tops[other][0].action == chosen[first].action \
                    and abs(tops[other][1] - tops[first][1]) == 1:
                chosen[other] = tops[other][0]
        else:
            tops = {t: s.undo[-1] for t, s in stacks.items() if s.undo}
            if not tops:
                raise ActionError("nothing to undo on this frame")
            first = max(tops, key=lambda t: tops[t].id)
            chosen = {first: tops[first]}
            other = next((t for t in tops if t != first), None)
            if other and chosen[first].action in GROUPED_ACTIONS and tops[other].action == chosen[first].action \
                    and tops[other].user_id == chosen[first].user_id and abs(tops[other].id - tops[first].id) == 1:
                chosen[other] = tops[other]
        for tool, rev in chosen.items():
            if rev.user_id != user.id:
                raise ActionError(
                    f"the last change to the {tool} tool here was made by {_user_name(session, rev.user_id)}; "
                    f"you can only {verb} your own changes, so edit the label instead"
                )
        saved: dict[str, LabelRecord] = {}
        for tool in TOOLS:
            cur = current_record(session, frame, tool, lane)
            if cur.version != expected[tool]:
                raise EditConflict(cur, expected[tool])
            saved[tool] = cur
        for tool, rev in chosen.items():
            target = _restore(rev.after if redo else rev.before, saved[tool])
            saved[tool] = save_label(
                session, target, frame_id=frame.id, expected_version=saved[tool].version,
                user_id=user.id, action=verb, lane=lane,
            )
        what = " and ".join(f"{t} {chosen[t].action}" for t in chosen)
        versions_txt = ", ".join(f"{t} v{saved[t].version}" for t in chosen)
        return EditResult(records=saved, changed=True, message=f"{verb}: {what} ({versions_txt})")

    return store.write(_tx)


def undo(store: Store, user: SessionUser, video_id: int, frame_index: int, versions: Mapping[str, int]) -> EditResult:
    """Revert your newest change on this frame."""
    return _step(store, user, video_id, frame_index, versions, redo=False)


def redo(store: Store, user: SessionUser, video_id: int, frame_index: int, versions: Mapping[str, int]) -> EditResult:
    """Re-apply the change you undid most recently on this frame."""
    return _step(store, user, video_id, frame_index, versions, redo=True)
