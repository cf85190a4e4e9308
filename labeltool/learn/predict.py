"""Inference with a trained :class:`ToolNet`: frames in, tool masks, tips and scores out.

:class:`Segmenter` holds the network and what it was trained with (work size, whether it
reads the background channel, the stored frame size). :meth:`Segmenter.predict` takes one
stored-size RGB frame (and the video's background when the model reads it) and returns
per-tool masks at the stored size, tips and scores:

- class probabilities are computed at the work size (the network with its BatchNorms folded
  into the convolutions, :func:`~labeltool.learn.net.fused_for_inference`; with ``flip=True``,
  off by default, averaged with those of the horizontally flipped frame,
  :func:`~labeltool.learn.refine.flip_average`) and brought to the stored size bilinearly, then
  along the frame's edges by
  the guided filter (``guided_radius_px``, :func:`~labeltool.learn.refine.guided_upsample`); a
  pixel belongs to the tool whose probability is highest (background included);
- **clean-up**: connected parts smaller than ``min_area_frac`` of the frame, or under a
  tenth of the tool's largest part, are dropped (a tool cut in two by the other keeps both
  halves);
- **score** = mean winning probability over the tool's work-size mask, times a size factor
  for tiny masks (a tool not found scores ``1 -`` its highest probability anywhere: a sure
  absence scores high); the sampler's ``--rank uncertainty`` reads ``1 - score`` together
  with the disagreement with the previous frame that every proposer flags (``iou_prev``,
  ``tip_jump_px``; :func:`labeltool.sample.strata.frame_difficulty`);
- **tip**: with a tip head (models trained since issue 15's third round), the tool's heatmap
  decoded near its own work-size mask and near the mask rule's tip
  (:func:`labeltool.learn.tips.decode_tip`), mapped to stored pixels; without one (older
  checkpoints), :func:`labeltool.propose.tips.mask_to_tip_xy` on the work-size mask (the
  rule's lengths scale with the width), mapped to stored pixels, then moved by the model's
  learned ``tip_offset`` along and across the tool's axis
  (:func:`~labeltool.learn.refine.apply_tip_offset`; learned at training from the curated tips,
  :func:`labeltool.learn.learned.learned_tip_offset`).

Every step works on whole arrays (no per-pixel Python): about 10 ms per 640x480 frame on top
of the network's forward pass (two with ``flip``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from labeltool.learn.features import background_difference, input_array, to_work
from labeltool.learn.net import CLASS_OF_TOOL, N_CLASSES, ToolNet, fused_for_inference
from labeltool.learn.refine import (
    GUIDED_EPS,
    GUIDED_RADIUS_PX,
    apply_tip_offset,
    flip_average,
    guided_upsample,
)
from labeltool.learn.tips import decode_tip
from labeltool.propose.tips import DEFAULT_TIP_RULE, mask_to_tip_xy

MIN_AREA_FRAC = 0.0008  # 0.08 % of the frame (245 px at 640x480)
FLIP = False            # test-time flip averaging (labeltool.learn.refine): off, it hurt unseen videos


@dataclass
class ToolPrediction:
    mask: np.ndarray | None          # (H, W) bool at the stored size, None = not found
    tip_xy: tuple[float, float] | None
    score: float


def clean_mask(mask: np.ndarray, min_area_px: int) -> np.ndarray:
    """Drop parts smaller than ``min_area_px`` or a tenth of the largest part.

    The connected parts are labelled inside the mask's bounding box only (a tool covers a
    small part of the frame).
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return np.zeros(mask.shape, bool)
    cols = np.flatnonzero(mask.any(axis=0))
    box = (slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask[box].astype(np.uint8), connectivity=8)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.zeros(n, bool)
    keep[1:] = areas >= max(min_area_px, int(0.1 * areas.max()))
    out = np.zeros(mask.shape, bool)
    out[box] = keep[lab]
    return out


def class_masks(prob: np.ndarray) -> dict[int, np.ndarray]:
    """``{class: (h, w) bool}`` where that tool class has the highest of the ``(3, h, w)``
    probabilities (ties as ``argmax``: the lower class wins), without an ``argmax`` pass."""
    bg, left, right = prob[0], prob[1], prob[2]
    return {1: (left > bg) & (left >= right), 2: (right > bg) & (right > left)}


class Segmenter:
    """A trained network plus its input settings; cheap :meth:`predict` per frame."""

    def __init__(self, net: ToolNet, *, work_wh: tuple[int, int], background: bool,
                 size_wh: tuple[int, int] | None = None, tip_rule: str = DEFAULT_TIP_RULE,
                 flip: bool = FLIP, guided_radius_px: int = GUIDED_RADIUS_PX,
                 tip_offset: tuple[float, float] = (0.0, 0.0)) -> None:
        self.net = fused_for_inference(net)
        self.work_wh = (int(work_wh[0]), int(work_wh[1]))
        self.background = bool(background)
        self.size_wh = None if size_wh is None else (int(size_wh[0]), int(size_wh[1]))
        self.tip_rule = tip_rule
        self.flip = bool(flip)
        self.guided_radius_px = int(guided_radius_px)
        self.guided_eps = GUIDED_EPS
        self.tip_offset = (float(tip_offset[0]), float(tip_offset[1]))

    def outputs(self, rgb: np.ndarray, background: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """``(3, h, w)`` float32 class probabilities at the work size for one stored-size frame, and
        the ``(2, h, w)`` left/right tip heatmap logits (``None`` for a model without a tip head)."""
        import torch

        work = to_work(rgb, self.work_wh)
        bg = None
        if self.background:
            if background is None:
                raise ValueError("this model reads the video's background; pass background= (median_background)")
            bg = background_difference(work, background)
        x = input_array(work, bg)
        if self.flip:  # the image (and background) flipped, the position channels where they are
            flipped = x.copy()
            flipped[:3] = x[:3, :, ::-1]
            flipped[5:] = x[5:, :, ::-1]
            x = np.stack([x, flipped])
        else:
            x = x[None]
        x = torch.from_numpy(x).contiguous(memory_format=torch.channels_last)
        with torch.inference_mode():
            out = self.net(x)
            prob = out[:, :N_CLASSES].softmax(1).numpy()
            tips = out[:, N_CLASSES:].numpy() if out.shape[1] > N_CLASSES else None
        if not self.flip:
            return prob[0], None if tips is None else tips[0]
        return flip_average(prob[0], prob[1]), None if tips is None else 0.5 * (tips[0] + tips[1][[1, 0], :, ::-1])

    def probabilities(self, rgb: np.ndarray, background: np.ndarray | None = None) -> np.ndarray:
        """``(3, h, w)`` float32 class probabilities at the work size for one stored-size frame."""
        return self.outputs(rgb, background)[0]

    def predict(self, rgb: np.ndarray, background: np.ndarray | None = None) -> dict[str, ToolPrediction]:
        """Per tool: mask at the stored size, tip, score (see the module docstring)."""
        h, w = rgb.shape[:2]
        prob, tips = self.outputs(rgb, background)
        return self.from_probabilities(prob, (h, w), rgb=rgb, tip_logits=tips)

    def from_probabilities(self, prob: np.ndarray, size_hw: tuple[int, int], rgb: np.ndarray | None = None,
                           tip_logits: np.ndarray | None = None) -> dict[str, ToolPrediction]:
        """Masks, tips and scores at ``size_hw`` from ``(3, h, w)`` work-size probabilities
        (with the stored-size frame ``rgb``: guided by its edges, :func:`guided_upsample`; with
        ``(2, h, w)`` ``tip_logits``: the tips from the tip head, :func:`decode_tip`)."""
        h, w = size_hw
        ph, pw = prob.shape[1:]
        if rgb is not None and self.guided_radius_px > 0:
            full = class_masks(guided_upsample(prob, rgb, radius_px=self.guided_radius_px, eps=self.guided_eps))
        else:
            full = class_masks(np.stack([cv2.resize(np.ascontiguousarray(p), (w, h), interpolation=cv2.INTER_LINEAR)
                                         for p in prob]))
        small_masks = class_masks(prob)
        min_area = max(1, int(MIN_AREA_FRAC * h * w))
        min_area_small = max(1, int(MIN_AREA_FRAC * ph * pw))
        out: dict[str, ToolPrediction] = {}
        for tool, cls in CLASS_OF_TOOL.items():
            mask = clean_mask(full[cls], min_area)
            area = int(np.count_nonzero(mask))
            if not area:
                out[tool] = ToolPrediction(mask=None, tip_xy=None, score=round(float(1.0 - prob[cls].max()), 4))
                continue
            small = clean_mask(small_masks[cls], min_area_small)
            if not small.any():  # a thin tool that only the full size resolves
                small = cv2.resize(mask.astype(np.uint8), (pw, ph)) > 0
            score = float(prob[cls][small].mean()) * min(1.0, area / (4.0 * min_area))
            tip = mask_to_tip_xy(small, tool, self.tip_rule)
            if tip_logits is not None:
                tip = decode_tip(tip_logits[cls - 1], small, around_xy=tip)
            if tip is not None:  # pixel centres: full = (small + 0.5) * scale - 0.5
                tip = ((tip[0] + 0.5) * w / pw - 0.5, (tip[1] + 0.5) * h / ph - 0.5)
            if tip is not None and tip_logits is None:
                tip = apply_tip_offset(mask, tool, tip, self.tip_offset)
            out[tool] = ToolPrediction(mask=mask, tip_xy=tip, score=round(score, 4))
        return out
