"""Propagate a corrected mask to the next N frames as proposals (never over human edits).

One call is one :class:`~labeltool.store.models.Run` with proposer ``"propagate"``; every
propagated label goes through :func:`labeltool.store.labels.apply_proposal`, so a frame a
person already touched keeps its label (``kept-human``), and the propagated ones are marked
``flags["propagated"] = True`` with the source frame, method and who asked for it. The flow
route (:func:`labeltool.refine.propagate.flow_propagate`, the one optical-flow propagation)
re-seeds from a human label when it passes one (a person's mask beats a warped one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy.orm import Session

import labeltool
from labeltool.curate.actions import ActionError, current_record
from labeltool.curate.users import SessionUser, lane_for
from labeltool.masks import mask_iou
from labeltool.record import LabelRecord, LabelStatus, check_tool
from labeltool.refine.propagate import Propagated, flow_propagate, left_view_at, sam2_propagate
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


def propagate(
    store: Store, user: SessionUser, video_id: int, frame_index: int, tool: str, n_frames: int,
    *, segmenter: Any = None,
) -> PropagateResult:
    """Propagate ``tool``'s mask from ``frame_index`` to the next ``n_frames`` frames."""
    check_tool(tool, ActionError)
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

    if segmenter is not None:  # SAM 2's tracker; a person's label is kept (it does not re-seed the tracker)
        method = f"sam2-video:{getattr(segmenter, 'model_id', 'sam2')}"
        results = sam2_propagate(segmenter, rgbs, source.mask, source.tip_xy)
        steps = [Propagated(human[i].mask, human[i].tip_xy, kept=True) if i in human else r
                 for i, r in enumerate(results, start=1)]
        stopped = frames[len(results) + 1].index if len(results) + 1 < len(frames) else None
    else:
        method = "dis-optical-flow"
        steps = flow_propagate(rgbs, source.mask, source.tip_xy,
                               keep={i: (rec.mask, rec.tip_xy) for i, rec in human.items()})
        at = left_view_at(steps, len(frames))
        stopped = frames[at].index if at is not None else None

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
            if step.kept:
                outcomes[fr.index] = "kept-human"
                prev = step.mask
                continue
            mask, tip = step.mask, step.tip_xy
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
