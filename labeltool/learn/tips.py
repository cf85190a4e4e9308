"""Tips as the residents set them: a heatmap head trained on their tip clicks, decoded per tool.

The mask rule (:mod:`labeltool.propose.tips`) finds a tip from the shape of a mask: where the
mask misses the jaws, or where the residents' convention differs from the rule, the tip is off
by the length of the jaws. The learned network therefore has two more output channels (left,
right): a **spatial softmax** over each is a probability map of where that tool's tip lies,
trained on the curated tips themselves (the same clicks a resident makes in the Review tab),
so the convention is whatever the residents used.

- **Targets** (:func:`tip_heatmaps`): per tool, a Gaussian of :data:`TIP_SIGMA_PX` work pixels
  at the curated tip (peak 1), rendered at the work size before augmentation and warped with
  the image, like the masks; after the crop, a tool whose peak is not inside it (or that has
  no visible tip) contributes nothing (:func:`tip_targets`).
- **Loss** (:func:`tip_loss`): the cross-entropy between the normalised target and the spatial
  softmax of the tool's logits, averaged over the tools that have a target.
- **Decoding** (:func:`decode_tip`): the highest logit among the pixels within
  :data:`NEAR_MASK_PX` of the tool's own mask (so the other tool's tip cannot be taken) and
  within :data:`SEARCH_PX` of the tip the mask rule gives (the rule finds the tool's distal
  end from the mask's shape, a cue that holds on a video the model never saw; the head then
  places the tip there as the residents do), then the softmax-weighted centroid of the 5x5
  window around it (sub-pixel).
"""

from __future__ import annotations

import cv2
import numpy as np

TIP_SIGMA_PX = 1.5       # target spread at the work size (3 px in a 640x480 frame)
NEAR_MASK_PX = 4         # the tip is looked for within this many work pixels of the tool's mask
MIN_PEAK = 0.5           # a warped target whose peak fell below this is outside the crop
WINDOW = 2               # the sub-pixel centroid's half window (5x5)
SEARCH_PX = 8            # work pixels around the mask rule's tip the head may move it (16 px at 640x480)


def tip_heatmaps(tips_xy: list[tuple[float, float] | None], work_wh: tuple[int, int],
                 sigma_px: float = TIP_SIGMA_PX) -> np.ndarray:
    """``(h, w, 2)`` float32: a Gaussian (peak 1) at each of the left and right work-size tips
    (pixel centres; ``None``: a zero channel)."""
    w, h = work_wh
    out = np.zeros((h, w, 2), np.float32)
    ys, xs = np.arange(h, dtype=np.float32)[:, None], np.arange(w, dtype=np.float32)[None, :]
    for k, tip in enumerate(tips_xy[:2]):
        if tip is not None:
            out[..., k] = np.exp(-((xs - tip[0]) ** 2 + (ys - tip[1]) ** 2) / (2.0 * sigma_px ** 2))
    return out


def tip_targets(maps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(N, h, w, 2)`` warped heatmaps → ``(N, 2, h*w)`` target distributions and an ``(N, 2)``
    bool of which tools have one (peak at least :data:`MIN_PEAK` inside the crop)."""
    n, h, w, _ = maps.shape
    flat = maps.transpose(0, 3, 1, 2).reshape(n, 2, h * w)
    valid = flat.max(axis=2) >= MIN_PEAK
    total = flat.sum(axis=2, keepdims=True)
    return np.where(valid[..., None], flat / np.maximum(total, 1e-6), 0.0).astype(np.float32), valid


def tip_loss(tip_logits, target, valid):
    """Mean spatial cross-entropy over the tools with a target (torch; 0 when none has one)."""
    n, k, h, w = tip_logits.shape
    logp = tip_logits.reshape(n, k, h * w).log_softmax(-1)
    per_tool = -(target * logp).sum(-1)
    count = valid.sum()
    return (per_tool * valid).sum() / count.clamp(min=1)


def decode_tip(logits: np.ndarray, mask_work: np.ndarray, near_px: int = NEAR_MASK_PX,
               around_xy: tuple[float, float] | None = None, search_px: float = SEARCH_PX
               ) -> tuple[float, float] | None:
    """Work-size ``(x, y)`` of one tool's tip from its ``(h, w)`` logits, looked for near its
    ``(h, w)`` bool work-size mask and, with ``around_xy`` (the mask rule's tip), within
    ``search_px`` of it (``None`` when the mask is empty)."""
    if not mask_work.any():
        return None
    h, w = logits.shape
    k = 2 * near_px + 1
    near = cv2.dilate(mask_work.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    if around_xy is not None:
        ys, xs = np.ogrid[:h, :w]
        near &= (xs - around_xy[0]) ** 2 + (ys - around_xy[1]) ** 2 <= search_px ** 2
        if not near.any():
            return float(around_xy[0]), float(around_xy[1])
    masked = np.where(near, logits, -np.inf)
    y, x = np.unravel_index(int(np.argmax(masked)), masked.shape)
    y0, y1, x0, x1 = max(y - WINDOW, 0), min(y + WINDOW + 1, h), max(x - WINDOW, 0), min(x + WINDOW + 1, w)
    win = masked[y0:y1, x0:x1].astype(np.float64)
    weight = np.exp(win - win.max())
    weight[~np.isfinite(win)] = 0.0
    ys, xs = np.mgrid[y0:y1, x0:x1]
    total = weight.sum()
    return float((weight * xs).sum() / total), float((weight * ys).sum() / total)
