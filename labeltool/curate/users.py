"""Who is working, which videos they may open, and in which label lane they edit.

- :class:`SessionUser` is the logged-in person as the server resolved them (from the session
  token, never from anything a page or client says).
- Roles: **residents** see the videos of their active assignments and edit that
  assignment's lane (lane 1+ is an independent second annotation); **engineers** and
  **leads** see every video and edit lane 0 unless they hold an assignment of their own.
- :func:`lane_for` is the one access check every curation action makes; it raises
  :class:`AccessDenied` with a message naming what to do.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from sqlalchemy.orm import Session

from labeltool.curate import service
from labeltool.store import StoreError
from labeltool.store.assignments import video_lane
from labeltool.store.gold import is_gold
from labeltool.store.videos import frame_with_video

if TYPE_CHECKING:
    from labeltool.store.models import Frame

GOLD_LANE_OFFSET = 1000  # a resident's own lane on gold frames: GOLD_LANE_OFFSET + user id
SCORED_ROLES = ("resident",)  # the roles labelled against gold frames (labeltool.curate.gold)

SEES_ALL_VIDEOS = ("engineer", "lead")  # roles that may open any video


class AccessDenied(StoreError):
    """The user may not open this video."""


@dataclass(frozen=True)
class SessionUser:
    """The logged-in person, as resolved on the server."""

    id: int
    name: str
    role: str

    @property
    def sees_all_videos(self) -> bool:
        return self.role in SEES_ALL_VIDEOS


def lane_for(session: Session, user: SessionUser, video_id: int) -> int:
    """The label lane ``user`` edits in ``video_id``; raises :class:`AccessDenied`.

    Residents need an active assignment; engineers and leads may open any video (lane 0
    unless they hold an assignment of their own).
    """
    exists, lane = video_lane(session, user.id, video_id)
    if not exists:
        raise AccessDenied(f"video {video_id} does not exist; pick a video from your queue")
    return _video_lane(user, lane)


def _video_lane(user: SessionUser, assigned: int | None) -> int:
    if assigned is None:
        if user.sees_all_videos:
            return 0
        raise AccessDenied("this video is not assigned to you; pick one from your queue or ask a lead to assign it")
    return assigned


def open_frame(session: Session, user: SessionUser, video_id: int, index: int) -> tuple[Frame, int, int]:
    """``(frame with its video, lane_for the video, frame_lane of the frame)`` in one query.

    The same checks, in the same order, with the same errors as :func:`lane_for`, then the
    frame lookup, then :func:`frame_lane` (when the frame is missing, those run one by one).
    """
    found = service.frame_access(session, user.id, int(video_id), int(index))
    if found is None:
        lane = lane_for(session, user, video_id)  # no such video, or not this user's: its error
        frame = frame_with_video(session, video_id, int(index))  # no such frame: its error
        return frame, lane, frame_lane(session, user, frame.id, lane)
    frame, assigned, gold = found
    lane = _video_lane(user, assigned)
    return frame, lane, gold_lane(user.id) if gold and user.role in SCORED_ROLES else lane


def gold_lane(user_id: int) -> int:
    """A resident's own lane on gold frames (starts from the machine proposal, like lane 1+)."""
    return GOLD_LANE_OFFSET + int(user_id)


def is_gold_lane(lane: int) -> bool:
    return int(lane) >= GOLD_LANE_OFFSET


def frame_lane(session: Session, user: SessionUser, frame_id: int, lane: int) -> int:
    """The lane ``user`` reads and writes on one frame, given ``lane`` = :func:`lane_for` of its video
    (the access check, done first): that lane, or, for a resident on a gold frame, their own gold
    lane (:mod:`labeltool.curate.gold`). The one rule every per-frame read and write of
    :mod:`labeltool.curate` goes through."""
    if user.role in SCORED_ROLES and is_gold(session, int(frame_id)):
        return gold_lane(user.id)
    return lane
