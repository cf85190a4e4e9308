"""Ground-truth depth of a synthetic dataset (``labeltool synth``), for upper-bound checks.

- ``gt``: the exact depth map, camera ``z`` in metres of the nearest tool or pad surface,
  recomputed from the scene geometry by :meth:`GroundTruth.depth` (what a perfect depth
  model would output). It is cheap to recompute, so it is not cached in the store.
- ``gt-tip``: the camera depth of the ground-truth tip point itself. No depth map holds
  it (the tip is the midpoint of the jaw tips, inside or between the jaws), so this oracle
  isolates the fit and the metrics from how depth is read at a tip.

Both need the dataset folder (``--gt-dir``); stored frame ``i`` reads native frame
``Frame.source_index``. Maps are resized to the stored frame size when it differs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeltool.track3d.depth.base import DepthBackend, DepthError, FrameRef, check_map


class GroundTruthSet:
    """Loads each video's :class:`~labeltool.synth.GroundTruth` once."""

    def __init__(self, gt_dir: Path) -> None:
        self.gt_dir = Path(gt_dir)
        if not (self.gt_dir / "ground_truth").is_dir():
            raise DepthError(
                f"--gt-dir {self.gt_dir} has no ground_truth/ folder; pass the folder that "
                "`labeltool synth` wrote (it holds Suturing/ and ground_truth/)"
            )
        self._loaded: dict[str, object] = {}

    def get(self, video: str):  # labeltool.synth.GroundTruth
        if video not in self._loaded:
            from labeltool.synth import load_ground_truth

            try:
                self._loaded[video] = load_ground_truth(self.gt_dir, video)
            except FileNotFoundError as exc:
                raise DepthError(f"{exc}; --gt-dir must be the dataset this store was ingested from") from None
        return self._loaded[video]


class GtDepth(DepthBackend):
    name = "gt"
    metric = True
    needs_rgb = False
    cacheable = False
    batch_size = 8
    description = "exact synthetic depth map (camera z, metres) from --gt-dir"

    def __init__(self, gt: GroundTruthSet) -> None:
        self.gt = gt
        self.cache_key = "gt"

    def predict(self, frames: list[FrameRef], rgbs: list[np.ndarray | None]) -> list[np.ndarray]:
        import cv2

        out = []
        for frame in frames:
            truth = self.gt.get(frame.video)
            depth = truth.depth(frame.source_index)
            if tuple(truth.size_wh) != tuple(frame.size_wh):
                depth = cv2.resize(depth, tuple(frame.size_wh), interpolation=cv2.INTER_NEAREST)
            out.append(check_map(depth, frame, self.name))
        return out


class GtTipDepth:
    """Point oracle: the ground-truth camera depth of each tool's tip (no map, no cache)."""

    name = "gt-tip"
    metric = True
    cache_key = "gt-tip"
    description = "camera depth of the ground-truth tip point (oracle), from --gt-dir"

    def __init__(self, gt: GroundTruthSet) -> None:
        self.gt = gt

    def tip_depth(self, video: str, source_index: np.ndarray, tool_index: np.ndarray) -> np.ndarray:
        truth = self.gt.get(video)
        return truth.tip_cam_xyz[np.asarray(source_index), np.asarray(tool_index), 2].astype(np.float64)
