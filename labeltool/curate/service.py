"""The work queue's reads: label states, proposal signals and sampler selections of a video.

The one module of :mod:`labeltool.curate` that queries the database itself; everything else
in the package goes through :mod:`labeltool.store`. Plain functions taking a session (the
caller owns the transaction), returning plain rows, cheap enough to run after every save:
no masks are decoded here.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from labeltool.record import TOOLS, LabelStatus
from labeltool.store.models import Frame, FrameSelection, Label, Proposal


def done_frame_count(session: Session, video_id: int, lane: int) -> int:
    """Done frames of a video in a lane: every tool's label in ``LabelStatus.DONE`` (one query)."""
    per_frame = (
        select(Label.frame_id)
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane, Label.status.in_(LabelStatus.values(LabelStatus.DONE)))
        .group_by(Label.frame_id)
        .having(func.count() >= len(TOOLS))
        .subquery()
    )
    return int(session.scalar(select(func.count()).select_from(per_frame)) or 0)


def frame_indices(session: Session, video_id: int) -> list[tuple[int, int]]:
    """``(frame_id, index)`` of every frame of the video, in frame order."""
    rows = session.execute(select(Frame.id, Frame.index).where(Frame.video_id == video_id).order_by(Frame.index))
    return [(int(fid), int(index)) for fid, index in rows]


def label_states(session: Session, video_id: int, lane: int,
                 frame_ids: Collection[int] | None = None) -> list[tuple[int, str, str, float | None, Any]]:
    """``(frame_id, tool, status, score, flags)`` of the video's current labels in ``lane`` (of
    ``frame_ids`` only, when given)."""
    query = (
        select(Label.frame_id, Label.tool, Label.status, Label.score, Label.flags)
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane)
    )
    if frame_ids is not None:
        query = query.where(Label.frame_id.in_(list(frame_ids)))
    return [tuple(r) for r in session.execute(query)]


def proposal_signals(session: Session, video_id: int,
                     frame_ids: Collection[int] | None = None) -> list[tuple[int, str, float | None, Any]]:
    """``(frame_id, tool, score, flags)`` of every proposal of the video (of ``frame_ids`` only, when
    given), oldest first (no masks)."""
    query = (
        select(Proposal.frame_id, Proposal.tool, Proposal.score, Proposal.payload["flags"])
        .join(Frame, Frame.id == Proposal.frame_id)
        .where(Frame.video_id == video_id)
        .order_by(Proposal.id)
    )
    if frame_ids is not None:
        query = query.where(Proposal.frame_id.in_(list(frame_ids)))
    return [tuple(r) for r in session.execute(query)]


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
