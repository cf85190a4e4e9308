"""Label reads and writes: proposals, human edits with optimistic concurrency, history.

Rules every caller relies on:

- :func:`apply_proposal` stores machine output in ``proposals`` (once per run, frame and
  tool) and only updates the current label while it is still ``proposed``; a label a human
  touched (corrected, accepted, rejected, absent) is never replaced by a proposal, and a
  frame flag a person set on a proposed label (``difficult``) stays when a proposal replaces it.
- :func:`save_label` is the one way a person changes a label. The caller passes the
  ``version`` it last saw; if someone saved in between, :class:`EditConflict` is raised with
  the current label and nothing is written.
- Every change appends a :class:`~labeltool.store.models.Revision` with the full before and
  after payloads, in the same transaction as the change.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from sqlalchemy import bindparam, insert, select, update
from sqlalchemy.orm import Session

from labeltool.record import DIFFICULT, TOOLS, LabelRecord, LabelStatus
from labeltool.store.db import StoreError, id_chunks as _chunks
from labeltool.store.models import Frame, Label, Proposal, Revision, User, Video, utcnow
from labeltool.store.users import user_name

STICKY_FLAGS = frozenset({DIFFICULT})  # a person's frame flags, kept when a proposal replaces the label


class EditConflict(StoreError):
    """Someone else saved this label since the editor loaded it."""

    def __init__(self, current: LabelRecord, expected_version: int) -> None:
        who = current.author or current.source
        super().__init__(
            f"this {current.tool} tool label was changed by {who} (now version "
            f"{current.version}, you edited version {expected_version}); reload to see "
            "their change, then edit again"
        )
        self.current = current
        self.expected_version = expected_version


def record_from_row(row: Label, *, author: str | None = None, frame: Frame | None = None) -> LabelRecord:
    tip = (row.tip_x, row.tip_y) if row.tip_x is not None and row.tip_y is not None else None
    return LabelRecord(
        tool=row.tool,
        rle={"size": [row.height, row.width], "counts": row.rle_counts},
        tip_xy=tip,
        visible=row.visible,
        score=row.score,
        status=LabelStatus(row.status),
        source=row.source,
        run_id=row.run_id,
        author=author,
        flags=dict(row.flags or {}),
        version=row.version,
        frame_id=row.frame_id,
        video_id=frame.video_id if frame is not None else None,
        frame_index=frame.index if frame is not None else None,
        label_id=row.id,
    )


def _content_values(record: LabelRecord) -> dict[str, Any]:
    """The label columns that hold ``record``'s content (everything but where and who)."""
    h, w = record.size_hw
    box = record.bbox_xyxy or (None,) * 4
    tip = record.tip_xy if record.tip_xy is not None else (None, None)
    return {
        "rle_counts": record.rle["counts"], "height": h, "width": w,
        "bbox_x0": box[0], "bbox_y0": box[1], "bbox_x1": box[2], "bbox_y1": box[3],
        "area": record.area, "tip_x": tip[0], "tip_y": tip[1], "visible": record.visible, "score": record.score,
        "status": record.status.value, "source": record.source, "run_id": record.run_id,
        "flags": dict(record.flags), "updated_at": utcnow(),
    }


_LABELS, _REVISIONS = Label.__table__, Revision.__table__
_CONTENT = ("rle_counts", "height", "width", "bbox_x0", "bbox_y0", "bbox_x1", "bbox_y1", "area", "tip_x", "tip_y",
            "visible", "score", "status", "source", "run_id", "flags", "updated_at")
# One statement for every save (compiled once): a version check and the whole new content.
_CAS_UPDATE = (
    update(_LABELS)
    .where(_LABELS.c.id == bindparam("b_id"), _LABELS.c.version == bindparam("b_expected"))
    .values(version=_LABELS.c.version + 1, author_id=bindparam("b_author"),
            **{k: bindparam(f"b_{k}", type_=_LABELS.c[k].type) for k in _CONTENT})
)


def _fill_row(row: Label, record: LabelRecord) -> None:
    for key, value in _content_values(record).items():
        setattr(row, key, value)


def _check_frame_size(session: Session, frame_id: int, record: LabelRecord) -> Frame:
    frame = session.get(Frame, frame_id)
    if frame is None:
        raise StoreError(f"frame {frame_id} does not exist in this store")
    video = frame.video
    if record.size_hw != (video.height, video.width):
        raise StoreError(
            f"mask is {record.size_hw[1]}x{record.size_hw[0]} but frames of {video.name} are "
            f"{video.width}x{video.height}; resize the mask to the frame size"
        )
    return frame


def _author_name(session: Session, user_id: int | None) -> str | None:
    return user_name(session, user_id)


def get_label_row(session: Session, frame_id: int, tool: str, lane: int = 0) -> Label | None:
    return session.scalar(
        select(Label).where(Label.frame_id == frame_id, Label.tool == tool, Label.lane == lane)
    )


def get_label(session: Session, frame_id: int, tool: str, lane: int = 0) -> LabelRecord | None:
    row = get_label_row(session, frame_id, tool, lane)
    if row is None:
        return None
    return record_from_row(row, author=_author_name(session, row.author_id), frame=session.get(Frame, frame_id))


def labels_of_frame(
    session: Session, frame: Frame, lane: int = 0, tools: Iterable[str] = TOOLS
) -> dict[str, LabelRecord]:
    """The frame's current labels in ``lane`` by tool, with author names (one query)."""
    rows = session.execute(
        select(Label, User.name).outerjoin(User, User.id == Label.author_id)
        .where(Label.frame_id == frame.id, Label.lane == lane, Label.tool.in_(list(tools)))
    ).all()
    return {row.tool: record_from_row(row, author=name, frame=frame) for row, name in rows}


def labels_of_video(
    session: Session, video_id: int, *, lane: int = 0, statuses: Iterable[LabelStatus] | None = None
) -> list[LabelRecord]:
    """The video's current labels in ``lane`` (only these statuses, when given), by frame and tool.

    Records carry ``frame_id``, ``video_id``, ``frame_index`` and the author's name. Curated
    training data is ``labels_of_video(s, vid, statuses=LabelStatus.EXPORTABLE)``.
    """
    q = (
        select(Label, Frame, User.name)
        .join(Frame, Frame.id == Label.frame_id)
        .outerjoin(User, User.id == Label.author_id)
        .where(Frame.video_id == video_id, Label.lane == lane)
        .order_by(Frame.index, Label.tool)
    )
    if statuses is not None:
        q = q.where(Label.status.in_(LabelStatus.values(statuses)))
    return [record_from_row(row, author=name, frame=frame) for row, frame, name in session.execute(q)]


def labels_for_frames(
    session: Session, frame_ids: Iterable[int], lane: int = 0
) -> dict[tuple[int, str], LabelRecord]:
    """Current labels keyed by ``(frame_id, tool)``."""
    ids = list(frame_ids)
    if not ids:
        return {}
    names = {u.id: u.name for u in session.scalars(select(User))}
    rows = session.execute(
        select(Label, Frame).join(Frame, Frame.id == Label.frame_id)
        .where(Label.frame_id.in_(ids), Label.lane == lane)
    ).all()
    return {
        (row.frame_id, row.tool): record_from_row(row, author=names.get(row.author_id), frame=frame)
        for row, frame in rows
    }


def _append_revision(
    session: Session,
    row: Label,
    *,
    action: str,
    user_id: int | None,
    before: dict[str, Any] | None,
    after: dict[str, Any],
) -> None:
    session.add(
        Revision(
            label_id=row.id, version=row.version, user_id=user_id, action=action,
            before=before, after=after, created_at=utcnow(),
        )
    )


def _frame_sizes(session: Session, frame_ids: list[int]) -> dict[int, tuple[int, int, str]]:
    """``frame_id -> (height, width, video name)`` of these frames (one query per chunk)."""
    out: dict[int, tuple[int, int, str]] = {}
    for chunk in _chunks(sorted(set(frame_ids))):
        rows = session.execute(
            select(Frame.id, Video.height, Video.width, Video.name).join(Video, Video.id == Frame.video_id)
            .where(Frame.id.in_(chunk)))
        out.update({int(fid): (int(h), int(w), name) for fid, h, w, name in rows})
    return out




def apply_proposal(
    session: Session, record: LabelRecord, *, frame_id: int, run_id: int, lane: int = 0
) -> str:
    """Store a proposal; returns ``"new"``, ``"replaced"``, ``"kept-human"`` or ``"duplicate"``."""
    return apply_proposals(session, [(frame_id, record)], run_id=run_id, lane=lane)[0]


def apply_proposals(
    session: Session, items: Sequence[tuple[int, LabelRecord]], *, run_id: int, lane: int = 0
) -> list[str]:
    """Store many proposals of one run at once (a frame's tools, or whole videos).

    Per ``(frame_id, record)``, in order, the outcome of :func:`apply_proposal`: ``"new"`` (a
    proposal and a new ``proposed`` label with its ``propose`` revision), ``"replaced"`` (the
    label was still proposed: it now holds this proposal, version + 1, one revision),
    ``"kept-human"`` (a person's label is kept; the proposal is stored only) or
    ``"duplicate"`` (the run already has a proposal for that frame and tool: nothing written).
    A few queries per 500 items and multi-row inserts, the same rows as one at a time.
    """
    sizes = _frame_sizes(session, [fid for fid, _ in items])
    for frame_id, record in items:
        if frame_id not in sizes:
            raise StoreError(f"frame {frame_id} does not exist in this store")
        h, w, name = sizes[frame_id]
        if record.size_hw != (h, w):
            raise StoreError(
                f"mask is {record.size_hw[1]}x{record.size_hw[0]} but frames of {name} are "
                f"{w}x{h}; resize the mask to the frame size"
            )
    ids = sorted({fid for fid, _ in items})
    seen: set[tuple[int, str]] = set()
    labels: dict[tuple[int, str], Label] = {}
    for chunk in _chunks(ids):
        seen.update((int(fid), tool) for fid, tool in session.execute(
            select(Proposal.frame_id, Proposal.tool).where(Proposal.run_id == run_id, Proposal.frame_id.in_(chunk))))
        labels.update(((r.frame_id, r.tool), r) for r in session.scalars(
            select(Label).where(Label.frame_id.in_(chunk), Label.lane == lane)))
    outcomes: list[str] = []
    proposals: list[dict[str, Any]] = []
    new: list[tuple[int, LabelRecord, dict[str, Any]]] = []
    revisions: list[dict[str, Any]] = []
    now = utcnow()
    for frame_id, record in items:
        key = (frame_id, record.tool)
        if key in seen:
            outcomes.append("duplicate")
            continue
        seen.add(key)
        record = record.with_changes(run_id=run_id, status=LabelStatus.PROPOSED)
        payload = record.to_payload()
        proposals.append({"run_id": run_id, "frame_id": frame_id, "tool": record.tool, "payload": payload,
                          "area": record.area, "score": record.score, "flags": payload["flags"], "created_at": now})
        row = labels.get(key)
        if row is None:
            new.append((frame_id, record, payload))
            outcomes.append("new")
        elif LabelStatus(row.status).is_human:
            outcomes.append("kept-human")
        else:
            kept = {k: v for k, v in (row.flags or {}).items() if k in STICKY_FLAGS}  # a person's frame flags stay
            if kept:
                record = record.with_changes(flags={**record.flags, **kept})
                payload = record.to_payload()
            before = record_from_row(row).to_payload()
            _fill_row(row, record)
            row.author_id = None
            row.version += 1
            revisions.append({"label_id": row.id, "version": row.version, "user_id": None, "action": "propose",
                              "before": before, "after": payload, "created_at": now})
            outcomes.append("replaced")
    if proposals:
        session.execute(insert(Proposal), proposals)
    if new:
        rows = [_row_values(record, frame_id=frame_id, lane=lane, now=now) for frame_id, record, _ in new]
        label_ids = session.scalars(insert(Label).returning(Label.id, sort_by_parameter_order=True), rows).all()
        revisions += [
            {"label_id": int(label_id), "version": 1, "user_id": None, "action": "propose", "before": None,
             "after": payload, "created_at": now}
            for label_id, (_fid, _record, payload) in zip(label_ids, new)
        ]
    session.flush()  # the replaced labels' new versions, before their revisions
    if revisions:
        session.execute(insert(Revision), revisions)
    return outcomes


def _row_values(record: LabelRecord, *, frame_id: int, lane: int, now: Any) -> dict[str, Any]:
    """The column values of a new label row holding ``record`` (version 1, no author)."""
    return {**_content_values(record), "frame_id": frame_id, "tool": record.tool, "lane": lane, "author_id": None,
            "version": 1, "created_at": now, "updated_at": now}


def save_label(
    session: Session,
    record: LabelRecord,
    *,
    frame_id: int,
    expected_version: int,
    user_id: int | None,
    action: str = "edit",
    lane: int = 0,
) -> LabelRecord:
    """Save a person's change of one label, refusing it if the label moved on.

    ``expected_version`` is the version the editor loaded (0 when no label existed).
    Raises :class:`EditConflict` (nothing written) when the stored version differs.
    """
    frame = _check_frame_size(session, frame_id, record)
    author = _author_name(session, user_id)
    record = record.with_changes(author=author)
    row = get_label_row(session, frame_id, record.tool, lane)
    if row is None:
        if expected_version != 0:
            raise StoreError(f"label {record.tool} of frame {frame_id} does not exist; reload")
        row = Label(frame_id=frame_id, tool=record.tool, lane=lane, version=1, created_at=utcnow())
        _fill_row(row, record)
        row.author_id = user_id
        session.add(row)
        session.flush()
        _append_revision(session, row, action=action, user_id=user_id, before=None, after=record.to_payload())
        return record_from_row(row, author=author, frame=frame)
    before = record_from_row(row, author=_author_name(session, row.author_id)).to_payload()
    # Compare-and-set in SQL, content included, so two transactions can never both pass the check.
    params = {f"b_{k}": v for k, v in _content_values(record).items()}
    result = session.execute(_CAS_UPDATE, {**params, "b_id": row.id, "b_expected": expected_version, "b_author": user_id})
    if result.rowcount != 1:
        session.refresh(row)
        current = record_from_row(row, author=_author_name(session, row.author_id), frame=frame)
        raise EditConflict(current, expected_version)
    label_id = row.id
    session.expire(row)  # the row changed in SQL; a later read in this transaction reloads it
    version = expected_version + 1
    session.execute(insert(_REVISIONS), {
        "label_id": label_id, "version": version, "user_id": user_id, "action": action, "before": before,
        "after": record.to_payload(), "created_at": utcnow()})
    return record.with_changes(version=version, label_id=label_id, frame_id=frame.id, video_id=frame.video_id,
                               frame_index=frame.index)


def revisions_for(session: Session, label_id: int) -> list[Revision]:
    return list(
        session.scalars(select(Revision).where(Revision.label_id == label_id).order_by(Revision.version))
    )


def flagged_frame_ids(session: Session, flag: str, *, video_ids: Iterable[int] | None = None,
                      lanes: Iterable[int] = (0,)) -> set[int]:
    """Ids of frames with a label (in ``lanes``) whose ``flags[flag]`` is set, e.g. ``difficult``."""
    q = select(Label.frame_id, Label.flags).where(Label.lane.in_(list(lanes)))
    if video_ids is not None:
        q = q.join(Frame, Frame.id == Label.frame_id).where(Frame.video_id.in_(list(video_ids)))
    return {int(fid) for fid, flags in session.execute(q) if isinstance(flags, dict) and flags.get(flag)}


def proposals_for(session: Session, frame_id: int, tool: str | None = None) -> list[LabelRecord]:
    """Every proposal stored for a frame (all runs), oldest first."""
    q = select(Proposal).where(Proposal.frame_id == frame_id).order_by(Proposal.id)
    if tool is not None:
        q = q.where(Proposal.tool == tool)
    return [
        LabelRecord.from_payload(p.payload, frame_id=p.frame_id) for p in session.scalars(q)
    ]
