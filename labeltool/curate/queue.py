"""The work queue: which videos a person sees, and in which order frames come up for correction.

- Residents see the videos of their active :class:`~labeltool.store.models.Assignment`
  rows and edit that assignment's label lane; engineers and leads see every video (lane 0;
  see :mod:`labeltool.curate.users`).
- Videos: those picked by the sampler (latest :class:`SamplingDecision` per video) first,
  then by name.
- Frames: the sampler's :class:`FrameSelection` frames first, then the rest; inside each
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

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from labeltool.curate.users import SessionUser
from labeltool.record import TOOLS, LabelStatus, frame_done
from labeltool.sample.strata import ProposalSignal, frame_difficulty
from labeltool.store.models import Assignment, Frame, FrameSelection, Label, Proposal, SamplingDecision, Video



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


def _picked_video_ids(session: Session) -> set[int]:
    latest = (
        select(SamplingDecision.video_id, func.max(SamplingDecision.id).label("last"))
        .group_by(SamplingDecision.video_id)
        .subquery()
    )
    rows = session.execute(
        select(SamplingDecision.video_id).join(latest, SamplingDecision.id == latest.c.last).where(SamplingDecision.picked.is_(True))
    ).all()
    return {r[0] for r in rows}


def done_count(session: Session, video_id: int, lane: int) -> int:
    """Done frames of a video: every tool's label is in ``LabelStatus.DONE`` (one query)."""
    per_frame = (
        select(Label.frame_id)
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane, Label.status.in_(LabelStatus.values(LabelStatus.DONE)))
        .group_by(Label.frame_id)
        .having(func.count() >= len(TOOLS))
        .subquery()
    )
    return int(session.scalar(select(func.count()).select_from(per_frame)) or 0)


def _done_counts(session: Session, video_ids: list[int], lanes: dict[int, int]) -> dict[int, int]:
    return {vid: done_count(session, vid, lanes[vid]) for vid in video_ids}


def visible_videos(session: Session, user: SessionUser) -> list[VideoItem]:
    """The videos ``user`` may open, sampled ones first."""
    if user.sees_all_videos:
        videos = list(session.scalars(select(Video).order_by(Video.name)))
        own = dict(
            session.execute(
                select(Assignment.video_id, Assignment.lane).where(Assignment.user_id == user.id, Assignment.active.is_(True))
            ).all()
        )
        lanes = {v.id: int(own.get(v.id, 0)) for v in videos}
    else:
        rows = session.execute(
            select(Video, Assignment.lane)
            .join(Assignment, Assignment.video_id == Video.id)
            .where(Assignment.user_id == user.id, Assignment.active.is_(True))
            .order_by(Video.name)
        ).all()
        videos = [v for v, _ in rows]
        lanes = {v.id: int(lane) for v, lane in rows}
    picked = _picked_video_ids(session)
    done = _done_counts(session, [v.id for v in videos], lanes)
    items = [
        VideoItem(video_id=v.id, name=v.name, lane=lanes[v.id], picked=v.id in picked, frames=v.frame_count, done=done[v.id])
        for v in videos
    ]
    return sorted(items, key=lambda it: (not it.picked, it.name))


def frame_items(session: Session, video_id: int, lane: int) -> list[FrameItem]:
    """Every frame of a video with its label status and hardness, in frame order."""
    frames = session.execute(select(Frame.id, Frame.index).where(Frame.video_id == video_id).order_by(Frame.index)).all()
    labels = session.execute(
        select(Label.frame_id, Label.tool, Label.status, Label.score, Label.flags)
        .join(Frame, Frame.id == Label.frame_id)
        .where(Frame.video_id == video_id, Label.lane == lane)
    ).all()
    selected: dict[int, float | None] = dict(
        session.execute(
            select(FrameSelection.frame_id, func.max(FrameSelection.difficulty))
            .join(Frame, Frame.id == FrameSelection.frame_id)
            .where(Frame.video_id == video_id)
            .group_by(FrameSelection.frame_id)
        ).all()
    )
    index_of = {int(fid): int(index) for fid, index in frames}
    status: dict[int, dict[str, str | None]] = {}
    signals: dict[int, dict[str, ProposalSignal]] = {}  # what is still the machine's, per frame and tool

    def signal(frame_id: int, tool: str, score: float | None, flags: Any) -> None:
        signals.setdefault(frame_id, {})[tool] = ProposalSignal.from_flags(
            frame_index=index_of[frame_id], tool=tool, score=score, flags=flags if isinstance(flags, dict) else {})

    for frame_id, tool, st, score, flags in labels:
        status.setdefault(frame_id, {})[tool] = st
        if st == LabelStatus.PROPOSED.value:
            signal(frame_id, tool, score, flags)
    if lane > 0:  # a second annotator starts from the machine proposals: rank by the newest ones
        for frame_id, tool, score, flags in session.execute(
            select(Proposal.frame_id, Proposal.tool, Proposal.score, Proposal.payload["flags"])
            .join(Frame, Frame.id == Proposal.frame_id).where(Frame.video_id == video_id).order_by(Proposal.id)
        ):
            if status.get(frame_id, {}).get(tool) is None:
                signal(frame_id, tool, score, flags)
    items = []
    for frame_id, index in frames:
        h = frame_hardness(list(signals.get(frame_id, {}).values()), selected.get(frame_id))
        items.append(
            FrameItem(
                index=int(index), frame_id=int(frame_id), selected=frame_id in selected, hardness=h,
                status={t: status.get(frame_id, {}).get(t) for t in TOOLS},
            )
        )
    return items


def queue_order(items: list[FrameItem]) -> list[FrameItem]:
    """Selected frames first, then the rest; hardest first inside each group."""
    return sorted(items, key=lambda it: (not it.selected, -it.hardness, it.index))


def next_unfinished(items: list[FrameItem], current_index: int | None = None) -> FrameItem | None:
    """The first unfinished frame in queue order, skipping ``current_index``."""
    for it in queue_order(items):
        if not it.done and it.index != current_index:
            return it
    return None
