"""What stays still in a video: the temporal background model of the ``classical`` proposer (pure).

A bench-top trial is filmed by a camera that does not move, so a robust temporal statistic
over frames spread across the whole video separates moving instruments (and thread) from
the bench, the pad and its clutter. From a sample of frames (at working resolution) this
module computes:

- the per-pixel temporal **median** colour and its 3x3 minimum and maximum (a pixel is
  foreground only when it leaves the range of its neighbourhood, which tolerates sub-pixel
  camera vibration and sharp static texture);
- a robust per-pixel **noise** level (median absolute deviation of the luminance, floored):
  flickering glints and noisy dark corners get a higher threshold;
- the **surface**: the median closed (max, then min filter) by a disc wider than a shaft,
  which removes dark narrow things (a tool that stayed in place, thread, ink lines) and
  keeps the pad, the bench and clutter: what a dark instrument is darker than. Where the
  median is much darker than a bright surface around it but the surface showed in some
  frames, a tool sat still there for most of the sample: the background takes the surface;
- the **field of view**: black letterbox bars (rows that stay near-black in every frame) or
  a circular field (a circle fitted to the edge of the region that is never lit), else the
  whole frame; and its **edge**, where an instrument can come in (the frame border inside
  the field of view and the rim of the field).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

BLACK_LEVEL = 16.0  # luminance a pixel never exceeds (90th percentile over time) outside the field of view
NOISE_FLOOR = 2.5  # luminance levels
BRIGHT_SURFACE = 90.0  # luminance of a surface a dark instrument stands out on
PARKED_RATIO = 0.6  # a static pixel darker than this fraction of the bright surface around it is not surface
_LUMA = np.float32([0.299, 0.587, 0.114])


@dataclass
class VideoBackground:
    """The static model of one video at working resolution ``(h, w)``."""

    rgb: np.ndarray  # (h, w, 3) float32 temporal median
    surface: np.ndarray  # (h, w, 3) float32 the median closed by a disc wider than a shaft (dark narrow things gone)
    lo: np.ndarray  # (h, w, 3) float32 3x3 minimum of the median
    hi: np.ndarray  # (h, w, 3) float32 3x3 maximum of the median
    noise: np.ndarray  # (h, w) float32 luminance noise level (levels)
    valid: np.ndarray  # (h, w) bool, inside the field of view
    edge: np.ndarray  # (h, w) bool, where instruments enter: frame border in view, rim of the field
    fov: str  # "full", "letterbox" or "circle"

    @property
    def lum(self) -> np.ndarray:
        return self.rgb @ _LUMA


def luminance(rgb: np.ndarray) -> np.ndarray:
    """``(..., 3)`` RGB -> ``(...)`` float32 luminance (OpenCV's weights)."""
    return np.asarray(rgb, dtype=np.float32) @ _LUMA


def _letterbox(black_rows: np.ndarray) -> tuple[int, int] | None:
    """Bar heights ``(top, bottom)`` from per-row black fractions, or None."""
    h = black_rows.size
    rows = black_rows > 0.97
    top = int(np.argmin(rows)) if not rows.all() else h
    bottom = int(np.argmin(rows[::-1])) if not rows.all() else h
    if top + bottom >= h or max(top, bottom) < max(2, int(0.03 * h)):
        return None
    return top, bottom


def _fit_circle(points_xy: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares circle ``(cx, cy, r, median residual)`` through ``(N, 2)`` points."""
    x, y = points_xy[:, 0], points_xy[:, 1]
    a = np.c_[2 * x, 2 * y, np.ones_like(x)]
    sol, *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
    cx, cy = sol[0], sol[1]
    r = float(np.sqrt(max(sol[2] + cx * cx + cy * cy, 0.0)))
    resid = float(np.median(np.abs(np.hypot(x - cx, y - cy) - r)))
    return float(cx), float(cy), r, resid


def field_of_view(p90_lum: np.ndarray) -> tuple[str, np.ndarray]:
    """``(kind, valid)`` from the per-pixel 90th percentile of luminance over time.

    Letterbox: whole rows at the top and bottom that stay near-black. Circle: the never-lit
    region covers all four corners and its edge is a circle (fitted; median residual under
    2 px). Anything else (a dark bench included: it has texture and tools cross it) is the
    full frame.
    """
    h, w = p90_lum.shape
    black = p90_lum < BLACK_LEVEL
    bars = _letterbox(black.mean(axis=1))
    if bars is not None:
        valid = np.zeros((h, w), bool)
        valid[bars[0]:h - bars[1]] = True
        return "letterbox", valid
    c = max(2, min(h, w) // 40)
    corners = [black[:c, :c], black[:c, -c:], black[-c:, :c], black[-c:, -c:]]
    if all(k.mean() > 0.9 for k in corners) and black.mean() > 0.01:
        lit = (~black).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(lit, connectivity=8)
        if n > 1:
            main = (lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)
            contours, _ = cv2.findContours(main, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            pts = np.concatenate([cnt.reshape(-1, 2) for cnt in contours]).astype(np.float64)
            inner = (pts[:, 0] > 0) & (pts[:, 0] < w - 1) & (pts[:, 1] > 0) & (pts[:, 1] < h - 1)
            if inner.sum() > 20:
                cx, cy, r, resid = _fit_circle(pts[inner])
                if resid < 2.0 and r > 0.25 * w:
                    yy, xx = np.mgrid[0:h, 0:w]
                    return "circle", np.hypot(xx - cx, yy - cy) < r - 1.0
    return "full", np.ones((h, w), bool)


def entry_edge(valid: np.ndarray, width: int = 2) -> np.ndarray:
    """``(h, w)`` bool: pixels of ``valid`` within ``width`` of the frame border or of the
    region outside the field of view."""
    outside = np.pad(~valid, width, constant_values=True).astype(np.uint8)
    near = cv2.dilate(outside, np.ones((2 * width + 1, 2 * width + 1), np.uint8))[width:-width, width:-width]
    return valid & (near > 0)


def build_background(frames_rgb: list[np.ndarray]) -> VideoBackground:
    """The static model from ``frames_rgb`` (each ``(h, w, 3)`` uint8, spread over the video)."""
    if not frames_rgb:
        raise ValueError("the background model needs at least one frame of the video")
    stack = np.stack(frames_rgb)
    med = np.median(stack, axis=0).astype(np.float32)
    lum = luminance(stack)
    med_lum = np.median(lum, axis=0)
    noise = 1.4826 * np.median(np.abs(lum - med_lum), axis=0) if len(frames_rgb) >= 3 else np.zeros_like(med_lum)
    noise = np.maximum(cv2.GaussianBlur(noise.astype(np.float32), (0, 0), 1.5), NOISE_FLOOR)
    p90 = np.percentile(lum, 90, axis=0)
    kind, valid = field_of_view(p90)
    kernel = np.ones((3, 3), np.uint8)
    w = med.shape[1]
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (max(15, w // 10) | 1,) * 2)
    surface = cv2.morphologyEx(med, cv2.MORPH_CLOSE, disc)
    # Something dark and narrow that sat still on a bright surface for most of the sample is an
    # instrument that paused (or thread, ink), not the surface: the background there is the
    # surface around it.
    surf_lum = luminance(surface)
    parked = (luminance(med) < PARKED_RATIO * surf_lum) & (surf_lum > BRIGHT_SURFACE) & (p90 > 0.75 * surf_lum)
    parked = cv2.dilate(parked.astype(np.uint8), kernel) > 0
    med = np.where(parked[..., None], surface, med).astype(np.float32)
    noise = np.where(parked, np.maximum(noise, 2 * NOISE_FLOOR), noise)
    return VideoBackground(rgb=med, surface=surface, lo=cv2.erode(med, kernel), hi=cv2.dilate(med, kernel),
                           noise=noise, valid=valid, edge=entry_edge(valid), fov=kind)
