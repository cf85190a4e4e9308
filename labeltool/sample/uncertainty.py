"""``labeltool sample --rank uncertainty``: the frames a trained model is least sure of, next.

After ``labeltool train`` and ``labeltool propose --proposer learned|yolo --model M``, the
frames worth a resident's time are those where M is unsure: correcting a frame the model
already gets right teaches it nothing. For each video:

- **remaining frames**: frames whose lane-0 labels are not done (``labeltool.record.frame_done``:
  a tool without a label, proposed or corrected is not done); human-finished frames are never
  picked again;
- **uncertainty** of a frame: the sampler's one per-frame difficulty formula
  (:func:`labeltool.sample.strata.frame_difficulty`) over M's latest proposals of that frame
  (of every run that used M): the mean of ``1 - score``, ``1 - iou_prev`` (disagreement with
  the model's own proposal for the previous frame), ``min(1, tip_jump_px / 20)`` and
  ``tool_missing``; frames M never proposed for are not ranked;
- **picks**: the ``frames_per_video`` most uncertain remaining frames, most uncertain first,
  skipping neighbours closer than 2 frames to a frame already taken while others are left
  (:func:`labeltool.sample.frames.rank_frames`, the rule that picks the sampler's hard frames).

The picks are stored as one new sampling batch of ``FrameSelection`` rows (reason
``uncertain``, difficulty = the uncertainty), in one transaction, so the work queue serves them
before anything else (:mod:`labeltool.curate.queue`: the newest batch's frames first, most
uncertain first) and the progress report counts them as work. Nothing else is changed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from sqlalchemy.orm import Session

from labeltool.record import frame_done
from labeltool.sample import service
from labeltool.sample.frames import MIN_GAP, UNCERTAIN, FramePick, rank_frames
from labeltool.sample.plan import SampleError
from labeltool.sample.strata import signals_to_frame_difficulty
from labeltool.store import Store
from labeltool.store.models_registry import ModelError, ModelInfo, get_model, latest_model
from labeltool.store.videos import get_video, list_videos

DEFAULT_FRAMES = 20


@dataclass(frozen=True)
class UncertaintyOptions:
    model: str | None = None           # id or name; None: the latest registered model
    videos: tuple[str, ...] = ()       # () = every video the model proposed for
    frames_per_video: int = DEFAULT_FRAMES
    min_gap: int = MIN_GAP
    batch: str | None = None

    def check(self) -> None:
        if self.frames_per_video < 1:
            raise SampleError(f"--frames-per-video must be at least 1 with --rank uncertainty, "
                              f"got {self.frames_per_video}")


@dataclass
class VideoRanking:
    video_id: int
    name: str
    frames: int
    remaining: int                     # frames not human-finished in lane 0
    ranked: int                        # of those, frames the model proposed for
    picks: list[FramePick] = field(default_factory=list)  # most uncertain first

    def row(self) -> dict[str, Any]:
        top = [p.difficulty for p in self.picks]
        why = (f"{len(self.picks)} most uncertain of {self.ranked} remaining frames the model proposed for"
               if self.ranked else "no remaining frame has a proposal of this model" if self.remaining
               else "every frame is done")
        return {"video": self.name, "frames": self.frames, "remaining": self.remaining, "ranked": self.ranked,
                "selected": len(self.picks), "max_uncertainty": max(top) if top else None,
                "min_selected": min(top) if top else None,
                "frames_selected": ",".join(str(p.frame_index) for p in self.picks), "why": why}


@dataclass
class UncertaintyPlan:
    batch: str
    model: ModelInfo
    run_ids: list[int]
    videos: list[VideoRanking]

    def table(self) -> list[dict[str, Any]]:
        return [v.row() for v in self.videos]

    def to_dict(self) -> dict[str, Any]:
        return {"batch": self.batch, "model": {"id": self.model.id, "name": self.model.name, "kind": self.model.kind},
                "run_ids": self.run_ids, "videos": self.table(),
                "frames": {v.name: [{"index": p.frame_index, "uncertainty": p.difficulty} for p in v.picks]
                           for v in self.videos}}


def default_batch_name(model: ModelInfo) -> str:
    return f"uncertain-m{model.id}-{datetime.now(UTC):%Y%m%d-%H%M%S}"


def rank_video(frame_count: int, statuses: dict[int, dict[str, str]], uncertainty: dict[int, float | None], *,
               n: int, min_gap: int = MIN_GAP) -> tuple[int, int, list[FramePick]]:
    """``(remaining, ranked, picks)`` of one video (pure): see the module docstring."""
    remaining = [i for i in range(frame_count) if not frame_done(statuses.get(i, {}))]
    values = {i: uncertainty.get(i) for i in remaining}
    ranked = sum(v is not None for v in values.values())
    picks = [FramePick(i, UNCERTAIN, round(float(values[i]), 4)) for i in rank_frames(values, n, min_gap=min_gap)]
    return len(remaining), ranked, picks


def _model(session: Session, ref: str | None) -> ModelInfo:
    if ref is not None:
        return get_model(session, ref)
    info = latest_model(session)
    if info is None:
        raise ModelError("--rank uncertainty needs a trained model and its proposals, and none is registered; "
                         "train one (`labeltool train --kind learned`) and propose with it "
                         "(`labeltool propose --proposer learned --model NAME`)")
    return info


def plan_uncertainty(session: Session, options: UncertaintyOptions) -> UncertaintyPlan:
    """Rank each video's remaining frames by the model's uncertainty (reads only)."""
    options.check()
    model = _model(session, options.model)
    run_ids = service.model_run_ids(session, model.id, model.kind)
    if not run_ids:
        raise SampleError(f"model {model.name!r} (id {model.id}) has proposed nothing yet; run "
                          f"`labeltool propose --proposer {model.kind} --model {model.name}` first")
    videos = [get_video(session, n) for n in options.videos] if options.videos else list_videos(session)
    signals = service.load_proposal_signals(session, [v.id for v in videos], run_ids=run_ids)
    if options.videos:
        silent = [v.name for v in videos if not signals[v.id]]
        if silent:
            raise SampleError(f"model {model.name!r} proposed nothing for {', '.join(silent)}; run `labeltool "
                              f"propose --proposer {model.kind} --model {model.name} --video {silent[0]}` first")
    else:
        videos = [v for v in videos if signals[v.id]]
    out = []
    for v in videos:
        remaining, ranked, picks = rank_video(
            v.frame_count, service.lane_statuses(session, v.id), signals_to_frame_difficulty(signals[v.id]),
            n=options.frames_per_video, min_gap=options.min_gap)
        out.append(VideoRanking(v.id, v.name, v.frame_count, remaining, ranked, picks))
    return UncertaintyPlan(batch=options.batch or default_batch_name(model), model=model, run_ids=run_ids,
                           videos=out)


def run_uncertainty(store: Store, options: UncertaintyOptions, *, dry_run: bool = False) -> UncertaintyPlan:
    """Plan (and unless ``dry_run``, store as one batch of frame selections) in one transaction."""
    if dry_run:
        return store.read(lambda s: plan_uncertainty(s, options))

    def work(session: Session) -> UncertaintyPlan:
        plan = plan_uncertainty(session, options)
        service.check_new_batch(session, plan.batch)
        for v in plan.videos:
            service.write_frame_selections(session, plan.batch, v.video_id, v.picks, check=False)
        return plan

    return store.write(work)
