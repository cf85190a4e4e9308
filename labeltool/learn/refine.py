"""Full-resolution refinement of the learned segmenter's output (pure numpy / OpenCV).

The network decides at the work size (320x240); a 640x480 frame has twice the detail. Two
steps bring the full-resolution frame back in, with cues any video has (edges in the image,
the mask's own shape), none of them particular to one scene:

- :func:`flip_average`: test-time flip averaging. The network was trained with horizontal
  flips (the image flips, the position channels stay, the left and right labels swap), so
  the flipped frame is a second view; its probabilities are flipped back, left and right
  swapped, and averaged with the first view's. An option (``Segmenter(flip=True)``), off by
  default: it helped on the curated videos' other frames and hurt on a video the model never
  saw (docs/propose.md, *Full-resolution refinement*).
- :func:`guided_upsample`: edge-aware upsampling of the class probabilities. Bilinear
  upsampling puts a tool's outline where the work-size probabilities cross, blurred over
  two stored pixels; the **guided filter** (He, Sun and Tang, 2010) takes each probability
  map as locally an affine function of the frame's luminance, so the outline moves onto the
  image edge within ``radius_px`` (where there is one: in flat regions the filter only
  smooths). ``eps`` is the edge strength, in the luminance variance of a window, below
  which the filter smooths rather than follows: at the default, a step of about 8 grey
  levels (of 255) counts as an edge, which the dark shafts on a dark bench of real
  endoscopic video still give, while JPEG block noise (1-3 levels) does not. Linear in the
  probabilities, so they still sum to one per pixel.
"""

from __future__ import annotations

import cv2
import numpy as np

GUIDED_RADIUS_PX = 4        # window radius at the stored size (640x480: 9x9 windows)
GUIDED_EPS = (8.0 / 255.0) ** 2


def flip_average(prob: np.ndarray, prob_flipped: np.ndarray) -> np.ndarray:
    """``(3, h, w)`` mean of a view's probabilities and the flipped view's, flipped back
    (``[:, :, ::-1]``) with the left (1) and right (2) classes swapped."""
    back = prob_flipped[[0, 2, 1], :, ::-1]
    return 0.5 * (prob + back)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """``(H, W)`` float32 luminance in ``[0, 1]`` of an ``(H, W, 3)`` uint8 RGB frame."""
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0


def _box(a: np.ndarray, radius_px: int) -> np.ndarray:
    k = 2 * radius_px + 1
    return cv2.boxFilter(a, cv2.CV_32F, (k, k), normalize=True, borderType=cv2.BORDER_REFLECT)


def guided_filter(guide: np.ndarray, src: np.ndarray, *, radius_px: int = GUIDED_RADIUS_PX,
                  eps: float = GUIDED_EPS) -> np.ndarray:
    """The guided filter of ``src`` (``(C, H, W)`` float32) by ``guide`` (``(H, W)`` float32).

    Per window ``w_k`` of radius ``radius_px``: ``q = a_k * I + b_k`` with
    ``a_k = cov(I, p) / (var(I) + eps)`` and ``b_k = mean(p) - a_k * mean(I)``; ``a`` and ``b``
    are averaged over the windows covering each pixel.
    """
    if guide.shape != src.shape[1:]:
        raise ValueError(f"guide is {guide.shape}, the maps are {src.shape[1:]}: resize them to one size first")
    mean_i = _box(guide, radius_px)
    var_i = _box(guide * guide, radius_px) - mean_i * mean_i
    out = np.empty_like(src, dtype=np.float32)
    for c in range(src.shape[0]):
        p = src[c].astype(np.float32, copy=False)
        mean_p = _box(p, radius_px)
        a = (_box(guide * p, radius_px) - mean_i * mean_p) / (var_i + np.float32(eps))
        b = mean_p - a * mean_i
        out[c] = _box(a, radius_px) * guide + _box(b, radius_px)
    return out


def guided_upsample(prob: np.ndarray, rgb: np.ndarray, *, radius_px: int = GUIDED_RADIUS_PX,
                    eps: float = GUIDED_EPS) -> np.ndarray:
    """``(3, H, W)`` probabilities at the size of ``rgb`` (``(H, W, 3)`` uint8) from ``(3, h, w)``
    ones: bilinear, then :func:`guided_filter` by the frame's luminance (``radius_px`` 0: bilinear only)."""
    h, w = rgb.shape[:2]
    up = np.stack([cv2.resize(np.ascontiguousarray(p), (w, h), interpolation=cv2.INTER_LINEAR) for p in prob])
    if radius_px <= 0:
        return up
    return guided_filter(luminance(rgb), up, radius_px=radius_px, eps=eps)


# -- the tip: the residents' convention, learned from their corrections ----------------------------
AXIS_REACH_PX = 60.0        # the distal part whose direction is the tool's axis at the tip (640 px wide)
MIN_TIP_SAMPLES = 3         # curated tips needed before an offset is learned


def tip_axes(mask: np.ndarray, tool: str, tip_xy: tuple[float, float],
             reach_px: float = AXIS_REACH_PX) -> tuple[np.ndarray, np.ndarray] | None:
    """``(along, across)`` unit vectors at the tip of a ``(H, W)`` bool mask: ``along`` the
    principal axis of the mask within ``reach_px`` (scaled with the width) of the tip, pointing
    from the tool's entry towards the tip; ``across`` its normal, mirrored for the right tool
    (so one offset serves both hands). ``None`` when too few pixels lie near the tip."""
    from labeltool.propose.tips import REFERENCE_WIDTH, _nonzero, entry_xy, major_axis

    ys, xs = _nonzero(mask)
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    tip = np.asarray(tip_xy, np.float64)
    near = pts[((pts - tip) ** 2).sum(1) <= (reach_px * mask.shape[1] / REFERENCE_WIDTH) ** 2]
    if len(near) < 3:
        return None
    along = major_axis(near)
    if (tip - entry_xy(mask, tool)) @ along < 0:
        along = -along
    across = np.array([-along[1], along[0]]) * (1.0 if tool == "left" else -1.0)
    return along, across


def tip_offset_of(mask: np.ndarray, tool: str, rule_tip_xy: tuple[float, float],
                  true_tip_xy: tuple[float, float]) -> tuple[float, float] | None:
    """``(along, across)`` px from the rule's tip on a curated mask to the curated tip, in
    units of a 640-pixel-wide frame (None: no axis)."""
    from labeltool.propose.tips import REFERENCE_WIDTH

    axes = tip_axes(mask, tool, rule_tip_xy)
    if axes is None:
        return None
    d = (np.asarray(true_tip_xy, np.float64) - np.asarray(rule_tip_xy, np.float64)) * REFERENCE_WIDTH / mask.shape[1]
    return float(d @ axes[0]), float(d @ axes[1])


def learn_tip_offset(offsets: list[tuple[float, float]]) -> tuple[float, float]:
    """The median ``(along, across)`` offset of :func:`tip_offset_of` over the curated tools;
    ``(0, 0)`` with fewer than :data:`MIN_TIP_SAMPLES`."""
    if len(offsets) < MIN_TIP_SAMPLES:
        return (0.0, 0.0)
    a = np.asarray(offsets, np.float64)
    return (round(float(np.median(a[:, 0])), 3), round(float(np.median(a[:, 1])), 3))


def apply_tip_offset(mask: np.ndarray, tool: str, tip_xy: tuple[float, float],
                     offset: tuple[float, float]) -> tuple[float, float]:
    """The rule's tip moved by a learned ``(along, across)`` offset (640-px units, scaled)."""
    from labeltool.propose.tips import REFERENCE_WIDTH

    if offset == (0.0, 0.0):
        return tip_xy
    axes = tip_axes(mask, tool, tip_xy)
    if axes is None:
        return tip_xy
    h, w = mask.shape
    s = w / REFERENCE_WIDTH
    x, y = np.asarray(tip_xy, np.float64) + s * (offset[0] * axes[0] + offset[1] * axes[1])
    return (float(min(max(x, 0.0), w - 1.0)), float(min(max(y, 0.0), h - 1.0)))
