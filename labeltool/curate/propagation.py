"""Propagate a corrected mask to the next N frames as proposals (never over human edits).

One call is one :class:`~labeltool.store.models.Run` with proposer ``"propagate"``; every
propagated label goes through :func:`labeltool.store.labels.apply_proposal`, so a frame a
person already touched keeps its label (``kept-human``), and the propagated ones are marked
``flags["propagated"] = True`` with the source frame, method and who asked for it. The flow
route re-seeds from a human label when it passes one (a person's mask beats a warped one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy.orm import Session

import labeltool
from labeltool.curate.actions import ActionError, check_tool, current_record
from labeltool.curate.users import SessionUser, lane_for
from labeltool.masks import mask_iou
from labeltool.record import LabelRecord, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import apply_proposal
from labeltool.store.runs import FINISHED, add_run, set_frames_done
from labeltool.store.videos import frame_rgb, frames_between, get_frame

if TYPE_CHECKING:
    from labeltool.store.models import Frame

MAX_PROPAGATE_FRAMES = 60


@dataclass(frozen=True)
class PropagateResult:
    run_id: int
    method: str
    outcomes: dict[int, str] = field(default_factory=dict)  # frame index -> apply_proposal outcome
    stopped_at: int | None = None  # frame index where the mask vanished

    @property
    def message(self) -> str:
        n_new = sum(1 for o in self.outcomes.values() if o in ("new", "replaced"))
        kept = sorted(i for i, o in self.outcomes.items() if o == "kept-human")
        parts = [f"propagated to {n_new} frame{'s' if n_new != 1 else ''} ({self.method}, run {self.run_id})"]
        if kept:
            parts.append(f"kept your edits on frame{'s' if len(kept) > 1 else ''} {', '.join(map(str, kept))}")
        if self.stopped_at is not None:
            parts.append(f"stopped at frame {self.stopped_at}: the mask left the view")
        return "; ".join(parts)


def _flow_steps(
    rgbs: list[np.ndarray], seed_mask: np.ndarray, seed_tip: tuple[float, float] | None,
    human: dict[int, LabelRecord],
) -> tuple[list[tuple[np.ndarray, tuple[float, float] | None] | None], int | None]:
    """Warp step by step; a human label at step ``i`` becomes the seed for the next step."""
    from labeltool.refine.propagate import MIN_AREA_PX, flow_backward, warp_mask, warp_point

    out: list[tuple[np.ndarray, tuple[float, float] | None] | None] = []
    mask, tip = seed_mask, seed_tip
    for i in range(1, len(rgbs)):
        if i in human:
            out.append(None)
            mask, tip = human[i].mask, human[i].tip_xy
            if not mask.any():  # the person marked it absent: nothing left to carry on
                return out, i
            continue
        flow = flow_backward(rgbs[i - 1], rgbs[i])
        mask = warp_mask(mask, flow)
        if int(mask.sum()) < MIN_AREA_PX:
            return out, i
        tip = warp_point(tip, flow) if tip is not None else None
        out.append((mask, tip))
    return out, None


def propagate(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, n_frames: int,
    *, segmenter: Any = None,
) -> PropagateResult:
    """Propagate ``tool``'s mask from ``frame_index`` to the next ``n_frames`` frames."""
    check_tool(tool)
    n_frames = int(n_frames)
    if not 1 <= n_frames <= MAX_PROPAGATE_FRAMES:
        raise ActionError(f"propagate to 1..{MAX_PROPAGATE_FRAMES} frames, not {n_frames}")

    def _read(session: Session) -> tuple[int, LabelRecord, list[Frame], list[np.ndarray], dict[int, LabelRecord]]:
        lane = lane_for(session, user, video_id)
        frame = get_frame(session, video_id, int(frame_index))
        frames = frames_between(session, video_id, frame.index, frame.index + n_frames)
        source = current_record(session, frame, tool, lane)
        human = {}
        for i, fr in enumerate(frames[1:], start=1):
            rec = current_record(session, fr, tool, lane)
            if rec.version and rec.status.is_human:
                human[i] = rec
        return lane, source, frames, [frame_rgb(session, f.id) for f in frames], human

    lane, source, frames, rgbs, human = store.read(_read)
    if source.is_empty:
        raise ActionError(f"the {tool} tool has no mask on frame {frame_index}; paint or refine it before propagating")
    if len(frames) < 2:
        raise ActionError(f"frame {frame_index} is the last frame of the video; there is nothing to propagate to")

    if segmenter is not None:
        from labeltool.refine.propagate import sam2_propagate

        method = f"sam2-video:{getattr(segmenter, 'model_id', 'sam2')}"
        results = sam2_propagate(segmenter, rgbs, source.mask, source.tip_xy)
        steps: list[Any] = [None if i + 1 in human else (r.mask, r.tip_xy) for i, r in enumerate(results)]
        stopped = frames[len(results) + 1].index if len(results) + 1 < len(frames) else None
    else:
        method = "dis-optical-flow"
        steps, stop_i = _flow_steps(rgbs, source.mask, source.tip_xy, human)
        stopped = frames[stop_i].index if stop_i is not None and stop_i not in human else None

    def _write(session: Session) -> PropagateResult:
        run = add_run(
            session, proposer="propagate", model_ids={"method": method}, code_version=labeltool.__version__,
            params={"video_id": video_id, "source_frame": int(frame_index), "tool": tool, "n_frames": n_frames,
                    "lane": lane, "user": user.name, "source_version": source.version},
            status=FINISHED,
        )
        outcomes: dict[int, str] = {}
        prev = source.mask
        for i, step in enumerate(steps, start=1):
            fr = frames[i]
            if step is None:
                outcomes[fr.index] = "kept-human"
                prev = human[i].mask
                continue
            mask, tip = step
            record = LabelRecord.from_mask(
                mask, tool=tool, tip_xy=tip, visible=True, score=None, status=LabelStatus.PROPOSED,
                source="propagate",
                flags={"propagated": True, "propagated_from": int(frame_index), "propagated_by": user.name,
                       "propagate_method": method, "iou_prev": round(mask_iou(prev, mask), 4)},
            )
            outcomes[fr.index] = apply_proposal(session, record, frame_id=fr.id, run_id=run.id, lane=lane)
            prev = mask
        set_frames_done(session, run.id, len(outcomes))
        return PropagateResult(run_id=run.id, method=method, outcomes=outcomes, stopped_at=stopped)

    return store.write(_write)
