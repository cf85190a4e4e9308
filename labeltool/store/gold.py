"""Gold frames: the rows marking reference frames, and the labels scoring reads (callers own the transaction).

The rules (who may mark, which frames qualify, which lane a resident edits) are
:mod:`labeltool.curate.gold`; the scores are :mod:`labeltool.review.gold`.
"""

from __future__ import annotations

from collections.abc import Iterable

from sqlalchemy import select
from sqlalchemy.orm import Session

from labeltool.store.models import Frame, GoldFrame, Label, User, Video


def gold_frame_ids(session: Session, video_id: int | None = None) -> set[int]:
    """Ids of the gold frames (of one video, or all)."""
    query = select(GoldFrame.frame_id)
    if video_id is not None:
        query = query.join(Frame, Frame.id == GoldFrame.frame_id).where(Frame.video_id == video_id)
    return {int(f) for f in session.scalars(query)}


def is_gold(session: Session, frame_id: int) -> bool:
    return session.scalar(select(GoldFrame.id).where(GoldFrame.frame_id == frame_id)) is not None


def add_gold_frames(session: Session, frame_ids: Iterable[int], *, added_by: str | None, source: str) -> list[int]:
    """Mark frames gold; returns the ids newly marked (frames already gold are left as they are)."""
    have = gold_frame_ids(session)
    new = [int(f) for f in dict.fromkeys(frame_ids) if int(f) not in have]
    for frame_id in new:
        session.add(GoldFrame(frame_id=frame_id, added_by=added_by, source=source))
    session.flush()
    return new


def remove_gold_frames(session: Session, frame_ids: Iterable[int]) -> int:
    rows = session.scalars(select(GoldFrame).where(GoldFrame.frame_id.in_([int(f) for f in frame_ids]))).all()
    for row in rows:
        session.delete(row)
    session.flush()
    return len(rows)


def gold_listing(session: Session) -> list[tuple[str, int, int, str | None, str]]:
    """``(video name, frame index, frame id, added_by, source)`` of every gold frame."""
    rows = session.execute(
        select(Video.name, Frame.index, Frame.id, GoldFrame.added_by, GoldFrame.source)
        .join(Frame, Frame.id == GoldFrame.frame_id).join(Video, Video.id == Frame.video_id)
        .order_by(Video.name, Frame.index)
    )
    return [(str(v), int(i), int(f), a, str(s)) for v, i, f, a, s in rows]


def gold_labels(session: Session, lanes: Iterable[int] | None = None) -> list[tuple[Label, str, int, int, str | None]]:
    """``(label, video name, video id, frame index, author name)`` of the labels on gold frames, in
    ``lanes`` (all when ``None``)."""
    query = (
        select(Label, Video.name, Video.id, Frame.index, User.name)
        .join(GoldFrame, GoldFrame.frame_id == Label.frame_id)
        .join(Frame, Frame.id == Label.frame_id).join(Video, Video.id == Frame.video_id)
        .outerjoin(User, User.id == Label.author_id)
        .order_by(Video.name, Frame.index, Label.tool, Label.lane)
    )
    if lanes is not None:
        query = query.where(Label.lane.in_(list(lanes)))
    return [(lab, str(v), int(vid), int(i), a) for lab, v, vid, i, a in session.execute(query)]


def lane_labels(session: Session, frame_ids: Iterable[int], lane_min: int) -> list[tuple[Label, str | None]]:
    """``(label, author name)`` of the labels on ``frame_ids`` in lanes ``>= lane_min``."""
    ids = [int(f) for f in frame_ids]
    if not ids:
        return []
    rows = session.execute(
        select(Label, User.name).outerjoin(User, User.id == Label.author_id)
        .where(Label.frame_id.in_(ids), Label.lane >= lane_min)
    )
    return [(lab, a) for lab, a in rows]
