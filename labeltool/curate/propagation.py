"""Propagate a corrected mask to the next N frames as proposals, with a confidence per frame.

One call is one :class:`~labeltool.store.models.Run` with proposer ``"propagate"``; every
propagated label goes through :func:`labeltool.store.labels.apply_proposal`, so a frame a
person already touched keeps its label (``kept-human``), and the propagated ones are marked
``flags["propagated"] = True`` with the source frame, method, who asked for it, and
``flags["propagation_confidence"]``: forward-backward consistency of the optical flow, or (with
SAM 2) the lower of SAM 2's presence score and its agreement with the flow
(:mod:`labeltool.refine.propagate`). That confidence is a component of the queue's one
difficulty formula (:func:`labeltool.sample.strata.frame_difficulty`), so low-confidence frames
rise in the queue and shade the timeline.

A person's label on the way re-seeds the flow, and with SAM 2 re-prompts its video predictor with
the person's masks (both tools, as separate objects, so a correction carries forward and the two
instruments keep their identities). The run stops early instead of drifting on: at the first
frame below ``min_confidence`` (default :data:`~labeltool.refine.propagate.MIN_CONFIDENCE`,
which is not stored), where the mask leaves the view, where SAM 2's two masks merge, or when
``should_stop()`` says so (the page's Cancel); what was computed before the stop is stored.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy.orm import Session

import labeltool
from labeltool.curate.actions import ActionError, current_record
from labeltool.curate.users import SessionUser, frame_lane, lane_for
from labeltool.masks import mask_iou
from labeltool.record import TOOLS, LabelRecord, LabelStatus, check_tool
from labeltool.refine.propagate import (
    CANCELLED,
    LEFT_VIEW,
    LOW_CONFIDENCE,
    MERGED,
    MIN_CONFIDENCE,
    Track,
    track_flow,
    track_sam2,
)
from labeltool.store import Store
from labeltool.store.labels import apply_proposal
from labeltool.store.runs import FINISHED, add_run, set_frames_done
from labeltool.store.videos import frame_rgb, frames_between, get_frame

if TYPE_CHECKING:
    from labeltool.store.models import Frame

MAX_PROPAGATE_FRAMES = 60
WHY = {
    LEFT_VIEW: "the mask left the view",
    LOW_CONFIDENCE: "confidence {c:.2f} is below {t:.2f}: the mask would drift",
    MERGED: "the two tools' masks merged (an identity swap)",
    CANCELLED: "cancelled",
}


@dataclass(frozen=True)
class PropagateResult:
    run_id: int
    method: str
    outcomes: dict[int, str] = field(default_factory=dict)  # frame index -> apply_proposal outcome
    stopped_at: int | None = None  # frame index the run did not reach (or did not keep)
    stop: str | None = None        # why: refine.propagate LEFT_VIEW / LOW_CONFIDENCE / MERGED / CANCELLED
    stop_confidence: float | None = None
    confidences: dict[int, float] = field(default_factory=dict)  # frame index -> propagation confidence
    min_confidence: float | None = MIN_CONFIDENCE

    @property
    def message(self) -> str:
        n_new = sum(1 for o in self.outcomes.values() if o in ("new", "replaced"))
        kept = sorted(i for i, o in self.outcomes.items() if o == "kept-human")
        parts = [f"propagated to {n_new} frame{'s' if n_new != 1 else ''} ({self.method}, run {self.run_id})"]
        if self.confidences:
            parts[0] += f", lowest confidence {min(self.confidences.values()):.2f}"
        if kept:
            parts.append(f"kept your edits on frame{'s' if len(kept) > 1 else ''} {', '.join(map(str, kept))}")
        if self.stop is not None and self.stopped_at is not None:
            why = WHY[self.stop].format(c=self.stop_confidence or 0.0, t=self.min_confidence or 0.0)
            parts.append(f"stopped at frame {self.stopped_at}: {why}")
        return "; ".join(parts)


@dataclass
class _Inputs:
    lane: int
    lanes: list[int]  # per frame: the lane, or a resident's gold lane on a gold frame (curate.users.frame_lane)
    source: dict[str, LabelRecord]
    frames: list[Frame]
    rgbs: list[np.ndarray]
    human: dict[int, dict[str, LabelRecord]]  # position in frames -> tool -> a person's label there


def _read(store: Store, user: SessionUser, video_id: int, frame_index: int, n_frames: int) -> _Inputs:
    def _tx(session: Session) -> _Inputs:
        lane = lane_for(session, user, video_id)
        frame = get_frame(session, video_id, int(frame_index))
        frames = frames_between(session, video_id, frame.index, frame.index + n_frames)
        lanes = [frame_lane(session, user, f.id, lane) for f in frames]
        source = {t: current_record(session, frame, t, lanes[0]) for t in TOOLS}
        human: dict[int, dict[str, LabelRecord]] = {}
        for i, fr in enumerate(frames[1:], start=1):
            for t in TOOLS:
                rec = current_record(session, fr, t, lanes[i])
                if rec.version and rec.status.is_human:
                    human.setdefault(i, {})[t] = rec
        return _Inputs(lane, lanes, source, frames, [frame_rgb(session, f.id) for f in frames], human)

    return store.read(_tx)


def _track(inp: _Inputs, tool: str, *, segmenter: Any, min_confidence: float | None,
           should_stop: Callable[[], bool] | None) -> tuple[str, Track]:
    source = inp.source[tool]
    if segmenter is not None:  # SAM 2's video predictor, mask-prompted, both tools as separate objects
        keep = {i: {t: (r.mask, r.tip_xy) for t, r in labels.items()} for i, labels in inp.human.items()}
        track = track_sam2(segmenter.tracker(), inp.rgbs, {t: inp.source[t].mask for t in TOOLS}, tool,
                           source.tip_xy, keep=keep, min_confidence=min_confidence, should_stop=should_stop)
        return f"sam2-video:{getattr(segmenter, 'model_id', 'sam2')}", track
    keep = {i: (labels[tool].mask, labels[tool].tip_xy) for i, labels in inp.human.items() if tool in labels}
    track = track_flow(inp.rgbs, source.mask, source.tip_xy, keep=keep, min_confidence=min_confidence,
                       should_stop=should_stop)
    return "dis-optical-flow", track


def propagate(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, n_frames: int,
    *, segmenter: Any = None, min_confidence: float | None = MIN_CONFIDENCE,
    should_stop: Callable[[], bool] | None = None,
) -> PropagateResult:
    """Propagate ``tool``'s mask from ``frame_index`` to the next ``n_frames`` frames (see the module
    docstring); ``segmenter``: a :class:`~labeltool.propose.sam2_backend.Sam2Segmenter` for SAM 2."""
    check_tool(tool, ActionError)
    n_frames = int(n_frames)
    if not 1 <= n_frames <= MAX_PROPAGATE_FRAMES:
        raise ActionError(f"propagate to 1..{MAX_PROPAGATE_FRAMES} frames, not {n_frames}")
    if min_confidence is not None and not 0.0 <= float(min_confidence) <= 1.0:
        raise ActionError(f"the confidence threshold must lie in [0, 1], got {min_confidence}")
    inp = _read(store, user, video_id, frame_index, n_frames)
    if inp.source[tool].is_empty:
        raise ActionError(f"the {tool} tool has no mask on frame {frame_index}; paint or refine it before propagating")
    if len(inp.frames) < 2:
        raise ActionError(f"frame {frame_index} is the last frame of the video; there is nothing to propagate to")
    method, track = _track(inp, tool, segmenter=segmenter, min_confidence=min_confidence, should_stop=should_stop)
    frames = inp.frames

    def _write(session: Session) -> PropagateResult:
        run = add_run(
            session, proposer="propagate", model_ids={"method": method}, code_version=labeltool.__version__,
            params={"video_id": video_id, "source_frame": int(frame_index), "tool": tool, "n_frames": n_frames,
                    "lane": inp.lane, "user": user.name, "source_version": inp.source[tool].version,
                    "min_confidence": min_confidence, "stopped": track.stop},
            status=FINISHED,
        )
        outcomes: dict[int, str] = {}
        confidences: dict[int, float] = {}
        prev = inp.source[tool].mask
        for i, step in enumerate(track.steps, start=1):
            fr = frames[i]
            if step.kept:
                outcomes[fr.index] = "kept-human"
                prev = step.mask
                continue
            mask, tip = step.mask, step.tip_xy
            confidences[fr.index] = float(step.confidence if step.confidence is not None else 1.0)
            record = LabelRecord.from_mask(
                mask, tool=tool, tip_xy=tip, visible=True, score=None, status=LabelStatus.PROPOSED,
                source="propagate",
                flags={"propagated": True, "propagated_from": int(frame_index), "propagated_by": user.name,
                       "propagate_method": method, "iou_prev": round(mask_iou(prev, mask), 4),
                       "propagation_confidence": round(confidences[fr.index], 4)},
            )
            outcomes[fr.index] = apply_proposal(session, record, frame_id=fr.id, run_id=run.id, lane=inp.lanes[i])
            prev = mask
        set_frames_done(session, run.id, len(outcomes))
        stopped = frames[track.stop_index].index if track.stop_index is not None else None
        return PropagateResult(run_id=run.id, method=method, outcomes=outcomes, stopped_at=stopped, stop=track.stop,
                               stop_confidence=track.stop_confidence, confidences=confidences,
                               min_confidence=min_confidence)

    return store.write(_write)
