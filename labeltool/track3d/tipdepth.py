"""Reading a depth map at a tooltip: pure functions on one map, one tip, one mask.

Rules (``--tip-depth``):

- ``pixel``: the value at the tip's nearest pixel, as the paper does. Fine when the tip
  lies on the tool (the paper takes an extreme pixel of the mask), but a tip *between* open
  jaws reads the background behind them.
- ``mask-nearest`` (default): the median depth of the tool's own mask pixels that are at
  most ``band_px`` farther from the tip than the nearest mask pixel (searched within
  ``search_px``). On the mask this is a small neighbourhood of the tip; between open jaws it
  is the inner edges of both jaws. Without a mask near the tip it falls back to ``pixel``.

Depth maps are ``(H, W)`` float in any unit; ``tip_xy`` is ``(u, v)`` = (column, row).
"""

from __future__ import annotations

import numpy as np

TIP_DEPTH_RULES: tuple[str, ...] = ("mask-nearest", "pixel")
SEARCH_PX = 32
BAND_PX = 1.0


def _pixel(depth_hw: np.ndarray, tip_xy: tuple[float, float]) -> float:
    h, w = depth_hw.shape
    x = min(max(int(round(float(tip_xy[0]))), 0), w - 1)
    y = min(max(int(round(float(tip_xy[1]))), 0), h - 1)
    return float(depth_hw[y, x])


def depth_at_tip(
    depth_hw: np.ndarray,
    tip_xy: tuple[float, float],
    mask_hw: np.ndarray | None = None,
    *,
    rule: str = "mask-nearest",
    search_px: int = SEARCH_PX,
    band_px: float = BAND_PX,
) -> float:
    """Depth at one tip (``nan`` when the map has no finite value there)."""
    if rule not in TIP_DEPTH_RULES:
        raise ValueError(f"tip depth rule must be one of {TIP_DEPTH_RULES}, got {rule!r}")
    d = np.asarray(depth_hw)
    if d.ndim != 2:
        raise ValueError(f"depth_hw must be a 2-D (H, W) map, got shape {d.shape}")
    value = _pixel(d, tip_xy)
    if rule == "pixel" or mask_hw is None:
        return value if np.isfinite(value) else float("nan")
    m = np.asarray(mask_hw, dtype=bool)
    if m.shape != d.shape:
        raise ValueError(f"mask {m.shape} and depth map {d.shape} must have the same (H, W)")
    h, w = d.shape
    u, v = float(tip_xy[0]), float(tip_xy[1])
    x0, x1 = max(int(np.floor(u)) - search_px, 0), min(int(np.ceil(u)) + search_px + 1, w)
    y0, y1 = max(int(np.floor(v)) - search_px, 0), min(int(np.ceil(v)) + search_px + 1, h)
    ys, xs = np.nonzero(m[y0:y1, x0:x1])
    if xs.size:
        dist = np.hypot(xs + x0 - u, ys + y0 - v)
        keep = dist <= search_px
        if np.any(keep):
            near = dist[keep] <= dist[keep].min() + band_px
            vals = d[ys[keep][near] + y0, xs[keep][near] + x0]
            vals = vals[np.isfinite(vals)]
            if vals.size:
                return float(np.median(vals))
    return value if np.isfinite(value) else float("nan")
