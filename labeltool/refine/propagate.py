"""Carry a corrected mask (and its tip) forward to the next frames.

Weight-free route: dense optical flow (OpenCV DIS) between consecutive frames. For each step
the *backward* flow (next → previous) is computed, so every pixel of the next frame looks
up where it came from and the mask is warped by a remap with nearest sampling (no holes,
no smearing). The tip moves with the flow too: the backward flow is inverted at the tip by
a short fixed-point iteration. Propagation stops early when the warped mask vanishes (the
tool left the view). Frames a person already labelled are *kept*: they are not warped, and
the flow carries on from the person's mask (re-seeding; a person's mask beats a warped one).

With SAM 2 configured, :func:`sam2_propagate` runs its video tracker seeded with the mask.

Conventions: frames ``(H, W, 3)`` uint8 RGB, masks ``(H, W)`` bool, tips ``(x, y)`` pixels.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

MIN_AREA_PX = 16  # a warped mask smaller than this means the tool has left the view


TipXY = tuple[float, float]


@dataclass(frozen=True)
class Propagated:
    """One frame after the seed: the warped mask and tip (``None`` when it left the frame), or,
    with ``kept``, the label a person already made there (returned as it is, not warped)."""

    mask: np.ndarray
    tip_xy: TipXY | None
    kept: bool = False


def _gray(rgb: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def flow_backward(prev_rgb: np.ndarray, next_rgb: np.ndarray) -> np.ndarray:
    """``(H, W, 2)`` flow from ``next_rgb`` to ``prev_rgb``: ``next(p) ≈ prev(p + flow(p))``."""
    import cv2

    if prev_rgb.shape != next_rgb.shape:
        raise ValueError(f"frames differ in size: {prev_rgb.shape} vs {next_rgb.shape}")
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    return dis.calc(_gray(next_rgb), _gray(prev_rgb), None)


def warp_mask(mask: np.ndarray, flow_back: np.ndarray) -> np.ndarray:
    """Warp a ``(H, W)`` mask of the previous frame into the next one with its backward flow."""
    import cv2

    h, w = mask.shape
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    map_x = gx + flow_back[..., 0]
    map_y = gy + flow_back[..., 1]
    out = cv2.remap(mask.astype(np.uint8), map_x, map_y, cv2.INTER_NEAREST, borderValue=0)
    return out.astype(bool)


def warp_point(tip_xy: tuple[float, float], flow_back: np.ndarray, *, iterations: int = 5) -> tuple[float, float] | None:
    """Where a point of the previous frame lands in the next one (``None`` if it leaves)."""
    h, w = flow_back.shape[:2]
    tx, ty = float(tip_xy[0]), float(tip_xy[1])
    qx, qy = tx, ty
    for _ in range(iterations):  # solve q + flow_back(q) = tip
        ix, iy = int(np.clip(round(qx), 0, w - 1)), int(np.clip(round(qy), 0, h - 1))
        fx, fy = flow_back[iy, ix]
        qx, qy = tx - float(fx), ty - float(fy)
    if not (0 <= qx < w and 0 <= qy < h):
        return None
    return (qx, qy)


def flow_propagate(
    frames_rgb: Sequence[np.ndarray], mask: np.ndarray, tip_xy: TipXY | None = None,
    *, keep: Mapping[int, tuple[np.ndarray, TipXY | None]] | None = None,
) -> list[Propagated]:
    """Propagate ``mask`` (on ``frames_rgb[0]``) to ``frames_rgb[1:]``, one result per frame.

    ``keep[i]`` (``i >= 1``) is ``(mask, tip_xy)`` of a label a person already made on frame
    ``i``: that frame comes back as it is (``kept=True``) and the flow re-seeds from it.
    Stops early when the warped mask vanishes (the tool left the view: see
    :func:`left_view_at`) or after a kept empty mask (the person marked the tool absent).
    """
    frames = list(frames_rgb)
    if not frames:
        return []
    if mask.shape != frames[0].shape[:2]:
        raise ValueError(f"mask is {mask.shape} but the frames are {frames[0].shape[:2]}")
    keep = keep or {}
    out: list[Propagated] = []
    cur, tip = mask.astype(bool), tip_xy
    for i in range(1, len(frames)):
        if i in keep:
            cur, tip = np.asarray(keep[i][0], dtype=bool), keep[i][1]
            out.append(Propagated(mask=cur, tip_xy=tip, kept=True))
            if not cur.any():  # the person said the tool is not there: nothing left to carry on
                break
            continue
        flow = flow_backward(frames[i - 1], frames[i])
        cur = warp_mask(cur, flow)
        if int(cur.sum()) < MIN_AREA_PX:
            break
        tip = warp_point(tip, flow) if tip is not None else None
        out.append(Propagated(mask=cur, tip_xy=tip))
    return out


def left_view_at(results: Sequence[Propagated], n_frames: int) -> int | None:
    """Position (in the frames given) where the mask left the view, or ``None`` when the
    propagation reached the last frame or stopped at a person's "absent"."""
    if len(results) >= n_frames - 1:
        return None
    if results and results[-1].kept and not results[-1].mask.any():
        return None
    return len(results) + 1


def sam2_propagate(
    segmenter: Any, frames_rgb: Sequence[np.ndarray], mask: np.ndarray, tip_xy: tuple[float, float] | None = None
) -> list[Propagated]:
    """Propagate with SAM 2's video tracker; the tip still follows the optical flow."""
    frames = list(frames_rgb)
    masks = segmenter.propagate(frames, mask)
    flows = flow_propagate(frames, mask, tip_xy) if tip_xy is not None else []
    out: list[Propagated] = []
    for i, m in enumerate(masks[1:]):
        m = np.asarray(m, dtype=bool)
        if int(m.sum()) < MIN_AREA_PX:
            break
        tip = flows[i].tip_xy if i < len(flows) else None
        out.append(Propagated(mask=m, tip_xy=tip))
    return out
