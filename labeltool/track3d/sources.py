"""Label sources: where the predicted 2D tips come from (``--labels``).

- ``accepted``: the curated lane-0 labels whose tip and mask are a person's
  (``LabelStatus.HUMAN_MASK``: accepted, corrected, absent); a label marked ``absent``
  says the tool is not in the frame (predicted occluded);
- ``run:ID``: the proposals of one proposer run (its ``Proposal`` rows);
- ``gt``: the synthetic ground-truth tips (needs ``--gt-dir``), for upper-bound checks.

A (frame, tool) is *covered* when the source made a decision for it: a tip (predicted
visible) or "not visible / absent" (predicted occluded, as is a visible label without a
tip). Uncovered frames (never curated, outside a partial run) are left out of the scores.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from labeltool.masks import rle_to_mask
from labeltool.record import TOOLS, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import labels_of_video
from labeltool.store.runs import get_run, run_ids, run_proposals
from labeltool.track3d.data import VideoData, gt_tips_for
from labeltool.track3d.errors import EvaluationError

SOURCE_HELP = "accepted, run:ID or gt"


@dataclass
class Tips:
    """One source's 2D predictions for one video: arrays over stored frames and tools."""

    covered: np.ndarray   # (T, 2) bool
    visible: np.ndarray   # (T, 2) bool, predicted visible with a tip
    tip_xy: np.ndarray    # (T, 2, 2) stored-frame pixels, nan where none
    masks: dict[tuple[int, int], Any] = field(default_factory=dict)  # (t, tool) -> RLE or callable

    def mask(self, t: int, tool: int) -> np.ndarray | None:
        m = self.masks.get((t, tool))
        if m is None:
            return None
        return m() if callable(m) else rle_to_mask(m)

    def leave_out(self, frames: np.ndarray) -> Tips:
        """The same tips with the frames where ``frames`` (``(T,)`` bool) holds left out of every score."""
        frames = np.asarray(frames, bool)
        self.covered[frames] = False
        self.visible[frames] = False
        self.tip_xy[frames] = np.nan
        for key in [k for k in self.masks if frames[k[0]]]:
            del self.masks[key]
        return self

    @classmethod
    def empty(cls, n_frames: int) -> Tips:
        return cls(
            covered=np.zeros((n_frames, 2), bool), visible=np.zeros((n_frames, 2), bool),
            tip_xy=np.full((n_frames, 2, 2), np.nan),
        )


@dataclass(frozen=True)
class LabelSource:
    spec: str          # as given: "accepted", "run:3", "gt"
    kind: str          # accepted | run | gt
    run_id: int | None = None
    title: str = ""    # for the table, e.g. "run 3 (florence-sam2)"


def parse_source(spec: str, store: Store, *, has_gt: bool) -> LabelSource:
    """Check a ``--labels`` value against the store; the title names what it is."""
    text = spec.strip()
    if text == "accepted":
        return LabelSource(text, "accepted", title="accepted labels")
    if text == "gt":
        if not has_gt:
            raise EvaluationError("--labels gt reads the synthetic ground-truth tips; pass --gt-dir DATASET_DIR")
        return LabelSource(text, "gt", title="ground-truth tips")
    if text.startswith("run:"):
        try:
            run_id = int(text[4:])
        except ValueError:
            raise EvaluationError(f"--labels {spec!r}: the run id must be a number, e.g. run:3") from None
        run = store.read(lambda s: get_run(s, run_id))
        if run is None:
            ids = store.read(run_ids)
            known = f"runs in the store: {', '.join(map(str, ids))}" if ids else "the store has no runs yet"
            raise EvaluationError(f"--labels {spec}: no run {run_id}; {known}")
        return LabelSource(text, "run", run_id=run_id, title=f"run {run_id} ({run.proposer})")
    raise EvaluationError(f"--labels {spec!r} is not a label source; use {SOURCE_HELP}")


def _fill(tips: Tips, t: int, k: int, *, visible: bool, tip: tuple[float, float] | None, mask: Any) -> None:
    tips.covered[t, k] = True
    if visible and tip is not None:
        tips.visible[t, k] = True
        tips.tip_xy[t, k] = tip
        tips.masks[(t, k)] = mask


def load_tips(store: Store, source: LabelSource, video: VideoData, gt=None) -> Tips:
    """The source's tips for every stored frame of ``video``."""
    tips = Tips.empty(video.n_frames)
    pos = {int(fid): t for t, fid in enumerate(video.frame_id)}
    if source.kind == "gt":
        truth = gt.get(video.name)
        uv, vis = gt_tips_for(video, truth)
        for t in range(video.n_frames):
            for k in range(2):
                src = int(video.source_index[t])
                _fill(tips, t, k, visible=bool(vis[t, k]), tip=tuple(uv[t, k]),
                      mask=lambda src=src, k=k: _gt_mask(truth, src, k, video.size_wh))
        return tips
    if source.kind == "accepted":
        records = store.read(lambda s: labels_of_video(s, video.video_id, lane=0, statuses=LabelStatus.HUMAN_MASK))
    else:
        records = store.read(lambda s: run_proposals(s, source.run_id, video.video_id))
    for rec in records:  # a person's "absent" predicts the tool occluded, whatever its visibility says
        _fill(tips, pos[int(rec.frame_id)], TOOLS.index(rec.tool),
              visible=rec.visible and rec.status is not LabelStatus.ABSENT, tip=rec.tip_xy, mask=rec.rle)
    return tips


def _gt_mask(truth, source_index: int, tool: int, size_wh: tuple[int, int]) -> np.ndarray:
    from labeltool.masks import resize_mask

    m = truth.mask(source_index, tool)
    return m if tuple(truth.size_wh) == tuple(size_wh) else resize_mask(m, (size_wh[1], size_wh[0]))
