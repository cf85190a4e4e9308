"""The work queue's reads: label states, proposal signals and sampler selections of a video.

The one module of :mod:`labeltool.curate` that queries the database itself; everything else
in the package goes through :mod:`labeltool.store`. Plain functions taking a session (the
caller owns the transaction), returning plain rows, cheap enough to run after every save:
no masks are decoded (or parsed) here, and nothing reads all videos' labels one video at a time.
On PostgreSQL every statement is a round trip, so what one handler needs together is read
together: a frame with its video, the user's lane and its gold mark (:func:`frame_access`),
the sampler's selections with the newest batch (:func:`selections`).
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

from sqlalchemy import and_, func, select
from sqlalchemy.orm import Session, joinedload

from labeltool.record import TOOLS, LabelStatus
from labeltool.store.db import id_chunks as _chunks
from labeltool.store.models import Assignment, Frame, FrameImage, FrameSelection, GoldFrame, Label, Proposal


def done_frame_counts(session: Session) -> dict[tuple[int, int], int]:
    """``(video_id, lane) -> done frames`` (every tool's label in ``LabelStatus.DONE``), one query.

    Reads only the done labels (the status index holds lane and frame too), never a video at a time.
    """
    per_frame = (
        select(Label.frame_id, Label.lane)
        .where(Label.status.in_(LabelStatus.values(LabelStatus.DONE)))
        .group_by(Label.frame_id, Label.lane)
        .having(func.count() >= len(TOOLS))
        .subquery()
    )
    rows = session.execute(
        select(Frame.video_id, per_frame.c.lane, func.count())
        .join(per_frame, per_frame.c.frame_id == Frame.id)
        .group_by(Frame.video_id, per_frame.c.lane)
    )
    return {(int(v), int(lane)): int(n) for v, lane, n in rows}


def gold_video_ids(session: Session) -> set[int]:
    """Videos with at least one gold frame (one query)."""
    return {int(v) for v in session.scalars(
        select(Frame.video_id).join(GoldFrame, GoldFrame.frame_id == Frame.id).distinct())}


def frame_indices(session: Session, video_id: int) -> list[tuple[int, int]]:
    """``(frame_id, index)`` of every frame of the video, in frame order."""
    rows = session.execute(select(Frame.id, Frame.index).where(Frame.video_id == video_id).order_by(Frame.index))
    return [(int(fid), int(index)) for fid, index in rows]


def label_versions(session: Session, video_id: int, lane: int) -> dict[tuple[int, str], int]:
    """``(frame_id, tool) -> version`` of the video's labels in ``lane`` (what changed since the last look)."""
    rows = session.execute(
        select(Label.frame_id, Label.tool, Label.version)
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane)
    )
    return {(int(fid), tool): int(v) for fid, tool, v in rows}


def label_version_summary(session: Session, video_id: int, lane: int) -> tuple[int, int, Any]:
    """``(labels, sum of their versions, newest updated_at)`` of the video's labels in ``lane``:
    one aggregate row. Versions only grow, so a change of any label moves the sum."""
    n, total, newest = session.execute(
        select(func.count(), func.coalesce(func.sum(Label.version), 0), func.max(Label.updated_at))
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane)).one()
    return int(n), int(total), newest


def label_versions_since(session: Session, video_id: int, lane: int, since: Any) -> dict[tuple[int, str], int]:
    """:func:`label_versions` of the labels saved at or after ``since`` (``updated_at``)."""
    rows = session.execute(
        select(Label.frame_id, Label.tool, Label.version)
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane, Label.updated_at >= since)
    )
    return {(int(fid), tool): int(v) for fid, tool, v in rows}


def label_states(
    session: Session, video_id: int, lane: int, frame_ids: Collection[int] | None = None
) -> list[tuple[int, str, str, float | None, Any]]:
    """``(frame_id, tool, status, score, flags)`` of the video's current labels in ``lane`` (of these frames)."""
    q = select(Label.frame_id, Label.tool, Label.status, Label.score, Label.flags)
    if frame_ids is None:
        return [tuple(r) for r in session.execute(
            q.join(Frame, Frame.id == Label.frame_id).where(Frame.video_id == video_id, Label.lane == lane))]
    out = []
    for chunk in _chunks(frame_ids):
        out += [tuple(r) for r in session.execute(q.where(Label.frame_id.in_(chunk), Label.lane == lane))]
    return out


def proposal_signals(
    session: Session, video_id: int, frame_ids: Collection[int] | None = None
) -> list[tuple[int, str, float | None, Any]]:
    """``(frame_id, tool, score, flags)`` of every proposal of the video (of these frames), oldest first.

    The flags are read from their own column: no proposal's mask is parsed."""
    q = select(Proposal.frame_id, Proposal.tool, Proposal.score, Proposal.flags).order_by(Proposal.id)
    if frame_ids is None:
        return [tuple(r) for r in session.execute(
            q.join(Frame, Frame.id == Proposal.frame_id).where(Frame.video_id == video_id))]
    out = []
    for chunk in _chunks(frame_ids):
        out += [tuple(r) for r in session.execute(q.where(Proposal.frame_id.in_(chunk)))]
    return out  # oldest first within each frame (a frame's rows never span two chunks)


def proposal_count(session: Session, video_id: int) -> int:
    """Proposals stored for the video (append-only: a new one changes the count)."""
    return int(session.scalar(
        select(func.count()).select_from(Proposal).join(Frame, Frame.id == Proposal.frame_id)
        .where(Frame.video_id == video_id)) or 0)


def selections(session: Session, video_id: int) -> tuple[dict[int, float | None], set[int]]:
    """The sampler's selections of the video in one query: ``frame_id -> difficulty`` (the highest
    of its batches) and the frame ids of the newest batch that selected frames of it (empty: none)."""
    rows = session.execute(
        select(FrameSelection.id, FrameSelection.frame_id, FrameSelection.difficulty, FrameSelection.batch)
        .join(Frame, Frame.id == FrameSelection.frame_id)
        .where(Frame.video_id == video_id)
    ).all()
    difficulty: dict[int, float | None] = {}
    for _sid, fid, d, _batch in rows:
        fid = int(fid)
        old = difficulty.get(fid)
        difficulty[fid] = d if old is None or (d is not None and d > old) else old  # SQL max(): NULLs ignored
    if not rows:
        return difficulty, set()
    newest = max(rows, key=lambda r: r[0])[3]
    return difficulty, {int(fid) for _sid, fid, _d, batch in rows if batch == newest}


def frame_access(session: Session, user_id: int, video_id: int, index: int) -> tuple[Any, int | None, bool] | None:
    """``(frame with its video loaded, lane of the user's active assignment or None, frame is gold)``
    in one query; ``None`` when the video has no frame ``index`` (or no such video)."""
    gold = select(GoldFrame.id).where(GoldFrame.frame_id == Frame.id).exists()
    row = session.execute(
        select(Frame, Assignment.lane, gold)
        .options(joinedload(Frame.video))
        .outerjoin(Assignment, and_(Assignment.video_id == Frame.video_id, Assignment.user_id == user_id,
                                    Assignment.active.is_(True)))
        .where(Frame.video_id == video_id, Frame.index == index)
    ).first()
    if row is None:
        return None
    frame, lane, is_gold = row
    return frame, None if lane is None else int(lane), bool(is_gold)


def newest_proposal_payloads(session: Session, frame_id: int, tools: Collection[str]) -> dict[str, Any]:
    """``tool -> payload`` of the newest proposal of each of these tools on the frame, one query."""
    newest = (select(func.max(Proposal.id))
              .where(Proposal.frame_id == frame_id, Proposal.tool.in_(list(tools))).group_by(Proposal.tool))
    return {tool: payload for tool, payload in session.execute(
        select(Proposal.tool, Proposal.payload).where(Proposal.id.in_(newest)))}


def frame_jpegs_at(session: Session, video_id: int, indices: Collection[int], skip: Collection[int] = ()) -> dict[int, bytes]:
    """``frame_id -> JPEG`` of the video's frames at these stored indices, but those in ``skip``
    (frame ids held decoded already), one query."""
    q = (select(Frame.id, FrameImage.jpeg).join(FrameImage, FrameImage.frame_id == Frame.id)
         .where(Frame.video_id == video_id, Frame.index.in_(list(indices))))
    if skip:
        q = q.where(Frame.id.not_in(list(skip)))
    return {int(fid): jpeg for fid, jpeg in session.execute(q)}
