"""Assignments: which person annotates which video, in which label lane.

One row per (video, user); ``active`` is cleared instead of deleting, so history stays.
Lane 0 is the curated label; lane 1+ an independent second annotation. The rules (who may be
assigned what, balancing) are :mod:`labeltool.sample.assign`; the access check built on these
rows is :func:`labeltool.curate.users.lane_for`. Callers own the transaction.
"""

from __future__ import annotations

from sqlalchemy import and_, select
from sqlalchemy.orm import Session

from labeltool.store.models import Assignment, Video


def video_lane(session: Session, user_id: int, video_id: int) -> tuple[bool, int | None]:
    """``(the video exists, the lane of the user's active assignment of it or None)``, one query."""
    row = session.execute(
        select(Video.id, Assignment.lane)
        .outerjoin(Assignment, and_(Assignment.video_id == Video.id, Assignment.user_id == user_id,
                                    Assignment.active.is_(True)))
        .where(Video.id == video_id)
    ).first()
    if row is None:
        return False, None
    return True, None if row[1] is None else int(row[1])


def user_lanes(session: Session, user_id: int) -> dict[int, int]:
    """``video_id -> lane`` of the user's active assignments."""
    rows = session.execute(
        select(Assignment.video_id, Assignment.lane).where(Assignment.user_id == user_id, Assignment.active.is_(True))
    ).all()
    return {int(v): int(lane) for v, lane in rows}


def assigned_videos(session: Session, user_id: int) -> list[tuple[Video, int]]:
    """``(video, lane)`` of the user's active assignments, by video name."""
    rows = session.execute(
        select(Video, Assignment.lane)
        .join(Assignment, Assignment.video_id == Video.id)
        .where(Assignment.user_id == user_id, Assignment.active.is_(True))
        .order_by(Video.name)
    ).all()
    return [(v, int(lane)) for v, lane in rows]


def active_assignments(session: Session, video_id: int | None = None) -> list[Assignment]:
    """Active assignments (of one video, when given), oldest first."""
    q = select(Assignment).where(Assignment.active.is_(True)).order_by(Assignment.id)
    if video_id is not None:
        q = q.where(Assignment.video_id == video_id)
    return list(session.scalars(q))


def activate(session: Session, *, video_id: int, user_id: int, lane: int) -> None:
    """Make ``user_id`` annotate ``video_id`` in ``lane`` (reusing their earlier row if any)."""
    row = session.scalar(select(Assignment).where(Assignment.video_id == video_id, Assignment.user_id == user_id))
    if row is None:
        session.add(Assignment(video_id=video_id, user_id=user_id, lane=lane, active=True))
    else:
        row.lane, row.active = lane, True
    session.flush()


def deactivate(session: Session, assignment: Assignment) -> None:
    assignment.active = False
