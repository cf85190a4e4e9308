"""The work queue's reads: label states, proposal signals and sampler selections of a video.

The one module of :mod:`labeltool.curate` that queries the database itself; everything else
in the package goes through :mod:`labeltool.store`. Plain functions taking a session (the
caller owns the transaction), returning plain rows, cheap enough to run after every save:
no masks are decoded (or parsed) here, and nothing reads all videos' labels one video at a time.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from labeltool.record import TOOLS, LabelStatus
from labeltool.store.db import id_chunks as _chunks
from labeltool.store.models import Frame, FrameSelection, GoldFrame, Label, Proposal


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


def selection_difficulty(session: Session, video_id: int) -> dict[int, float | None]:
    """``frame_id -> difficulty`` of the frames the sampler selected (the highest of its batches)."""
    rows = session.execute(
        select(FrameSelection.frame_id, func.max(FrameSelection.difficulty))
        .join(Frame, Frame.id == FrameSelection.frame_id)
        .where(Frame.video_id == video_id)
        .group_by(FrameSelection.frame_id)
    )
    return {int(fid): d for fid, d in rows}


def newest_selection(session: Session, video_id: int) -> set[int]:
    """Frame ids the newest sampling batch with frames of this video selected (empty: none)."""
    newest = session.scalar(
        select(FrameSelection.batch).join(Frame, Frame.id == FrameSelection.frame_id)
        .where(Frame.video_id == video_id).order_by(FrameSelection.id.desc()).limit(1)
    )
    if newest is None:
        return set()
    rows = session.scalars(
        select(FrameSelection.frame_id).join(Frame, Frame.id == FrameSelection.frame_id)
        .where(Frame.video_id == video_id, FrameSelection.batch == newest)
    )
    return {int(fid) for fid in rows}


