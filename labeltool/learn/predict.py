"""Inference with a trained :class:`ToolNet`: frames in, tool masks, tips and scores out.

:class:`Segmenter` holds the network and what it was trained with (work size, whether it
reads the background channel, the stored frame size). :meth:`Segmenter.predict` takes one
stored-size RGB frame (and the video's background when the model reads it) and returns
per-tool masks at the stored size, tips and scores:

- class probabilities are computed at the work size and resized bilinearly to the stored
  size; a pixel belongs to the tool whose probability is highest (background included);
- **clean-up**: connected parts smaller than ``min_area_frac`` of the frame, or under a
  tenth of the tool's largest part, are dropped (a tool cut in two by the other keeps both
  halves);
- **score** = mean winning probability over the mask, times a size factor for tiny masks;
  the **uncertainty** the sampler reads is ``1 - score`` (plus disagreement with the
  previous frame, which every proposer flags as ``iou_prev``);
- **tip**: :func:`labeltool.propose.tips.mask_to_tip_xy` on the work-size mask (the rule's
  lengths scale with the width), mapped to stored pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from labeltool.learn.features import background_difference, input_array, to_work
from labeltool.learn.net import CLASS_OF_TOOL, ToolNet
from labeltool.propose.tips import DEFAULT_TIP_RULE, mask_to_tip_xy

MIN_AREA_FRAC = 0.0008  # 0.08 % of the frame (245 px at 640x480)


@dataclass
class ToolPrediction:
    mask: np.ndarray | None          # (H, W) bool at the stored size, None = not found
    tip_xy: tuple[float, float] | None
    score: float


def clean_mask(mask: np.ndarray, min_area_px: int) -> np.ndarray:
    """Drop parts smaller than ``min_area_px`` or a tenth of the largest part."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return mask.astype(bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep_min = max(min_area_px, int(0.1 * areas.max()))
    keep = np.zeros(n, bool)
    keep[1:] = areas >= keep_min
    return keep[lab]


class Segmenter:
    """A trained network plus its input settings; cheap :meth:`predict` per frame."""

    def __init__(self, net: ToolNet, *, work_wh: tuple[int, int], background: bool,
                 size_wh: tuple[int, int] | None = None, tip_rule: str = DEFAULT_TIP_RULE) -> None:
        self.net = net.eval()
        self.work_wh = (int(work_wh[0]), int(work_wh[1]))
        self.background = bool(background)
        self.size_wh = None if size_wh is None else (int(size_wh[0]), int(size_wh[1]))
        self.tip_rule = tip_rule

    def probabilities(self, rgb: np.ndarray, background: np.ndarray | None = None) -> np.ndarray:
        """``(3, h, w)`` float32 class probabilities at the work size for one stored-size frame."""
        import torch

        work = to_work(rgb, self.work_wh)
        bg = None
        if self.background:
            if background is None:
                raise ValueError("this model reads the video's background; pass background= (median_background)")
            bg = background_difference(work, background)
        x = torch.from_numpy(input_array(work, bg)[None])
        with torch.inference_mode():
            return self.net(x)[0].softmax(0).numpy()

    def predict(self, rgb: np.ndarray, background: np.ndarray | None = None) -> dict[str, ToolPrediction]:
        """Per tool: mask at the stored size, tip, score (see the module docstring)."""
        h, w = rgb.shape[:2]
        prob = self.probabilities(rgb, background)
        return self.from_probabilities(prob, (h, w))

    def from_probabilities(self, prob: np.ndarray, size_hw: tuple[int, int]) -> dict[str, ToolPrediction]:
        h, w = size_hw
        ph, pw = prob.shape[1:]
        full = cv2.resize(np.ascontiguousarray(prob.transpose(1, 2, 0)), (w, h), interpolation=cv2.INTER_LINEAR)
        winner = full.argmax(axis=2)
        conf = full.max(axis=2)
        min_area = max(1, int(MIN_AREA_FRAC * h * w))
        small_winner = prob.argmax(axis=0)
        out: dict[str, ToolPrediction] = {}
        for tool, cls in CLASS_OF_TOOL.items():
            mask = clean_mask(winner == cls, min_area)
            if not mask.any():
                out[tool] = ToolPrediction(mask=None, tip_xy=None, score=float(1.0 - prob[cls].max()))
                continue
            area = int(mask.sum())
            score = float(conf[mask].mean()) * min(1.0, area / (4.0 * min_area))
            small = clean_mask(small_winner == cls, max(1, int(MIN_AREA_FRAC * ph * pw)))
            tip = mask_to_tip_xy(small if small.any() else cv2.resize(mask.astype(np.uint8), (pw, ph)) > 0,
                                 tool, self.tip_rule)
            if tip is not None:  # pixel centres: full = (small + 0.5) * scale - 0.5
                tip = ((tip[0] + 0.5) * w / pw - 0.5, (tip[1] + 0.5) * h / ph - 0.5)
            out[tool] = ToolPrediction(mask=mask, tip_xy=tip, score=round(score, 4))
        return out
