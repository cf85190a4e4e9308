"""The work queue: which videos a person sees, and in which order frames come up for correction.

- Residents see the videos of their active :class:`~labeltool.store.models.Assignment`
  rows and edit that assignment's label lane; engineers and leads see every video (lane 0;
  see :mod:`labeltool.curate.users`).
- Videos: those picked by the sampler (latest :class:`SamplingDecision` per video) first,
  then by name.
- Frames: the sampler's :class:`FrameSelection` frames first (those of the newest batch
  that selected frames of the video before older ones: after ``labeltool sample --rank
  uncertainty``, the frames the latest model is least sure of), then the rest; inside each
  group the hardest first, by the sampler's one difficulty formula over the labels still
  proposed (:func:`frame_hardness`: low proposer score, low ``iou_prev``, large
  ``tip_jump_px``, a lost tool), ties by frame index. A frame is *done* when every tool's
  label is done (:func:`labeltool.record.frame_done`, ``LabelStatus.DONE``: accepted,
  rejected or absent).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from labeltool.curate import service
from labeltool.curate.users import SCORED_ROLES, SessionUser, gold_lane, lane_for
from labeltool.record import DIFFICULT, OCCLUDED, TOOLS, LabelStatus, frame_done
from labeltool.sample.service import picked_video_ids
from labeltool.sample.strata import ProposalSignal, frame_difficulty
from labeltool.store import assignments
from labeltool.store.gold import gold_frame_ids
from labeltool.store.videos import list_videos


@dataclass(frozen=True)
class VideoItem:
    video_id: int
    name: str
    lane: int
    picked: bool
    frames: int
    done: int

    @property
    def label(self) -> str:
        mark = "★ " if self.picked else ""
        return f"{mark}{self.name} · {self.done}/{self.frames} done"


@dataclass(frozen=True)
class FrameItem:
    index: int
    frame_id: int
    selected: bool
    hardness: float
    status: dict[str, str | None]
    difficult: bool = False                 # a person flagged the frame difficult (in this lane)
    occluded: frozenset[str] = frozenset()  # tools a person marked occluded
    propagated: bool = False                # a still-proposed label of it came from a propagation
    newest: bool = False                    # selected by the newest sampling batch with frames of this video

    @property
    def done(self) -> bool:
        return frame_done(self.status)


def frame_hardness(signals: Sequence[ProposalSignal], selection_difficulty: float | None = None) -> float:
    """How likely a frame needs correction, in ``[0, 1]`` (1 = hardest).

    The sampler's one difficulty formula (:func:`labeltool.sample.strata.frame_difficulty`)
    over the frame's still-proposed labels, and at least the difficulty the sampler selected
    the frame with; 0 when nothing is known.
    """
    h = frame_difficulty(signals) or 0.0
    if selection_difficulty is not None:
        h = max(h, min(1.0, float(selection_difficulty)))
    return float(h)


def visible_videos(session: Session, user: SessionUser) -> list[VideoItem]:
    """The videos ``user`` may open, sampled ones first."""
    if user.sees_all_videos:
        own = assignments.user_lanes(session, user.id)
        videos = [(v, own.get(v.id, 0)) for v in list_videos(session)]
    else:
        videos = assignments.assigned_videos(session, user.id)
    picked = picked_video_ids(session)
    items = [
        VideoItem(video_id=v.id, name=v.name, lane=lane, picked=v.id in picked, frames=v.frame_count,
                  done=_done_count(session, user, v.id, lane))
        for v, lane in videos
    ]
    return sorted(items, key=lambda it: (not it.picked, it.name))


def frame_items(session: Session, video_id: int, lane: int, frame_ids: set[int] | None = None) -> list[FrameItem]:
    """Every frame of a video (or those of ``frame_ids``) with its label status and hardness, in frame order."""
    frames = service.frame_indices(session, video_id)
    if frame_ids is not None:
        frames = [(f, i) for f, i in frames if f in frame_ids]
    selected = service.selection_difficulty(session, video_id)
    newest = service.newest_selection(session, video_id)
    index_of = dict(frames)
    status: dict[int, dict[str, str | None]] = {}
    signals: dict[int, dict[str, ProposalSignal]] = {}  # what is still the machine's, per frame and tool
    marks: dict[int, dict[str, Any]] = {}  # a person's flags, per frame: difficult, occluded tools

    def signal(frame_id: int, tool: str, score: float | None, flags: Any) -> None:
        signals.setdefault(frame_id, {})[tool] = ProposalSignal.from_flags(
            frame_index=index_of[frame_id], tool=tool, score=score, flags=flags if isinstance(flags, dict) else {})

    for frame_id, tool, st, score, flags in service.label_states(session, video_id, lane, frame_ids):
        status.setdefault(frame_id, {})[tool] = st
        flags = flags if isinstance(flags, dict) else {}
        if flags.get(DIFFICULT) or flags.get(OCCLUDED):
            mark = marks.setdefault(frame_id, {"difficult": False, "occluded": set()})
            mark["difficult"] = mark["difficult"] or bool(flags.get(DIFFICULT))
            if flags.get(OCCLUDED):
                mark["occluded"].add(tool)
        if st == LabelStatus.PROPOSED.value:
            signal(frame_id, tool, score, flags)
    if lane > 0:  # a second annotator starts from the machine proposals: rank by the newest ones
        for frame_id, tool, score, flags in service.proposal_signals(session, video_id, frame_ids):
            if status.get(frame_id, {}).get(tool) is None:
                signal(frame_id, tool, score, flags)
    return [
        FrameItem(
            index=index, frame_id=frame_id, selected=frame_id in selected,
            hardness=frame_hardness(list(signals.get(frame_id, {}).values()), selected.get(frame_id)),
            status={t: status.get(frame_id, {}).get(t) for t in TOOLS},
            difficult=marks.get(frame_id, {}).get("difficult", False),
            occluded=frozenset(marks.get(frame_id, {}).get("occluded", ())),
            propagated=any(s.propagation_confidence is not None for s in signals.get(frame_id, {}).values()),
            newest=frame_id in newest,
        )
        for frame_id, index in frames
    ]


def frame_items_for(session: Session, user: SessionUser, video_id: int) -> list[FrameItem]:
    """:func:`frame_items` as ``user`` sees them (access checked): in their lane, and, for a resident,
    gold frames in their own gold lane (:func:`labeltool.curate.users.frame_lane`), unmarked."""
    lane = lane_for(session, user, video_id)
    items = frame_items(session, video_id, lane)
    gold = gold_frame_ids(session, video_id) if user.role in SCORED_ROLES else set()
    if not gold:
        return items
    mine = {it.frame_id: it for it in frame_items(session, video_id, gold_lane(user.id), gold)}
    return [mine.get(it.frame_id, it) for it in items]


def _done_count(session: Session, user: SessionUser, video_id: int, lane: int) -> int:
    if user.role in SCORED_ROLES and gold_frame_ids(session, video_id):
        return sum(1 for it in frame_items_for(session, user, video_id) if it.done)
    return service.done_frame_count(session, video_id, lane)


def queue_order(items: list[FrameItem]) -> list[FrameItem]:
    """Selected frames first (the newest batch's before older ones), then the rest; hardest first
    inside each group."""
    return sorted(items, key=lambda it: (not it.selected, not it.newest, -it.hardness, it.index))


def next_unfinished(items: list[FrameItem], current_index: int | None = None) -> FrameItem | None:
    """The first unfinished frame in queue order, skipping ``current_index``."""
    for it in queue_order(items):
        if not it.done and it.index != current_index:
            return it
    return None
