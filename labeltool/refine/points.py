"""Click-to-refine: improve a tool mask from positive and negative clicks, without weights.

The weight-free route is OpenCV GrabCut seeded from what the annotator already has: the
current mask is "probably tool", everything else "probably background", a disk around each
positive click is "surely tool" and around each negative click "surely background". GrabCut
then fits colour models to those seeds and cuts along image edges. It runs on a crop around
the mask and the clicks (so it costs tens of milliseconds, not seconds), and the result is
cleaned so the clicks always win: every positive click lies on the mask, no negative click
does, and only connected parts that touch a positive click or the old mask survive.

With SAM 2 configured (:class:`Sam2Refiner`), the same call prompts SAM 2 with the clicks
and the current mask's box instead.

Conventions: masks are ``(H, W)`` bool, images ``(H, W, 3)`` uint8 RGB, points ``(x, y)``
pixels in the image.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

PointXY = tuple[float, float]

SEED_RADIUS_PX = 6        # radius of the "surely" disk drawn at each click
CROP_MARGIN_PX = 48       # context kept around the mask and clicks for GrabCut
GRABCUT_ITERATIONS = 4
RIM_PX = 3                # width of the mask rim that starts as probably-background


class RefineError(ValueError):
    """Refinement input the annotator can fix (the message says how)."""


class Refiner(Protocol):
    name: str

    def refine(
        self, rgb: np.ndarray, mask: np.ndarray, positive_xy: Sequence[PointXY], negative_xy: Sequence[PointXY],
        *, exclude: np.ndarray | None = None, key: Any = None,
    ) -> np.ndarray: ...


def check_points(points_xy: Sequence[PointXY], size_hw: tuple[int, int], *, kind: str = "click") -> list[PointXY]:
    """Validate pixel points against the frame; raises :class:`RefineError` naming the point."""
    h, w = size_hw
    out = []
    for p in points_xy:
        x, y = float(p[0]), float(p[1])
        if not (np.isfinite(x) and np.isfinite(y)) or not (0 <= x < w and 0 <= y < h):
            raise RefineError(f"the {kind} at ({x:.0f}, {y:.0f}) is outside the {w}x{h} frame; click inside the image")
        out.append((x, y))
    return out


def _check_inputs(rgb: np.ndarray, mask: np.ndarray) -> None:
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise RefineError(f"image must be (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")
    if mask.shape != rgb.shape[:2]:
        raise RefineError(
            f"mask is {mask.shape[1]}x{mask.shape[0]} but the frame is {rgb.shape[1]}x{rgb.shape[0]}; "
            "reload the frame and try again"
        )


def _crop_box(mask: np.ndarray, points: Sequence[PointXY], size_hw: tuple[int, int]) -> tuple[int, int, int, int]:
    h, w = size_hw
    ys, xs = np.nonzero(mask)
    px = [p[0] for p in points] + ([xs.min(), xs.max()] if xs.size else [])
    py = [p[1] for p in points] + ([ys.min(), ys.max()] if ys.size else [])
    x0 = max(int(min(px)) - CROP_MARGIN_PX, 0)
    y0 = max(int(min(py)) - CROP_MARGIN_PX, 0)
    x1 = min(int(max(px)) + CROP_MARGIN_PX + 1, w)
    y1 = min(int(max(py)) + CROP_MARGIN_PX + 1, h)
    return x0, y0, x1, y1


def _keep_connected(result: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Connected components of ``result`` that overlap ``anchors``."""
    import cv2

    n, labels = cv2.connectedComponents(result.astype(np.uint8), connectivity=8)
    if n <= 2:
        return result
    keep = np.unique(labels[anchors & result])
    keep = keep[keep != 0]
    return np.isin(labels, keep)


def grabcut_refine(
    rgb: np.ndarray,
    mask: np.ndarray,
    positive_xy: Sequence[PointXY] = (),
    negative_xy: Sequence[PointXY] = (),
    *,
    exclude: np.ndarray | None = None,
    iterations: int = GRABCUT_ITERATIONS,
) -> np.ndarray:
    """GrabCut seeded from ``mask`` and the clicks; returns the refined ``(H, W)`` bool mask.

    ``exclude`` (e.g. the other tool's mask) is treated as surely background where it does
    not overlap ``mask``, so the cut does not leak into a neighbouring instrument.
    """
    import cv2

    _check_inputs(rgb, mask)
    size_hw = rgb.shape[:2]
    pos = check_points(positive_xy, size_hw, kind="positive click")
    neg = check_points(negative_xy, size_hw, kind="negative click")
    mask = mask.astype(bool)
    if not pos and not neg:
        raise RefineError("add at least one positive or negative click before refining")
    if not pos and not mask.any():
        raise RefineError("the mask is empty: add a positive click on the tool first")

    x0, y0, x1, y1 = _crop_box(mask, pos + neg, size_hw)
    crop = np.ascontiguousarray(rgb[y0:y1, x0:x1, ::-1])  # GrabCut wants BGR
    old = mask[y0:y1, x0:x1]
    # Proposals tend to spill over the tool edge, so the colour model of "tool" is seeded
    # from the mask's interior; its rim starts as probably-background and the cut decides.
    core = cv2.erode(old.astype(np.uint8), np.ones((2 * RIM_PX + 1,) * 2, np.uint8)).astype(bool)
    if core.sum() < 0.25 * max(int(old.sum()), 1):
        core = old
    seeds = np.where(core, cv2.GC_PR_FGD, cv2.GC_PR_BGD).astype(np.uint8)
    fg_u8 = np.zeros(old.shape, np.uint8)
    bg_u8 = np.zeros(old.shape, np.uint8)
    for x, y in pos:
        cv2.circle(fg_u8, (int(x) - x0, int(y) - y0), SEED_RADIUS_PX, 1, -1)
    for x, y in neg:
        cv2.circle(bg_u8, (int(x) - x0, int(y) - y0), SEED_RADIUS_PX, 1, -1)
    sure_bg = bg_u8.astype(bool)
    if exclude is not None:
        if exclude.shape != mask.shape:
            raise RefineError(f"exclude mask is {exclude.shape}, expected {mask.shape}")
        sure_bg |= exclude[y0:y1, x0:x1].astype(bool) & ~old & ~fg_u8.astype(bool)
    sure_fg = fg_u8.astype(bool) & ~sure_bg  # a negative click wins where disks overlap
    seeds[sure_fg] = cv2.GC_FGD
    seeds[sure_bg] = cv2.GC_BGD
    # Crop edges inside the image are background unless the old mask reaches them; edges on
    # the image border stay open, since tools enter the view from there.
    h, w = size_hw
    border = np.zeros_like(old)
    if y0 > 0:
        border[0, :] = True
    if y1 < h:
        border[-1, :] = True
    if x0 > 0:
        border[:, 0] = True
    if x1 < w:
        border[:, -1] = True
    seeds[border & ~old & ~sure_fg] = cv2.GC_BGD
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    try:
        cv2.grabCut(crop, seeds, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
        cut = (seeds == cv2.GC_FGD) | (seeds == cv2.GC_PR_FGD)
    except cv2.error:  # degenerate colour model (e.g. a flat crop): keep the seeds as they are
        cut = old.copy()
    cut = (cut | sure_fg) & ~sure_bg
    anchors = sure_fg | (old & cut)
    cut = _keep_connected(cut, anchors)
    out = mask.copy()
    out[y0:y1, x0:x1] = cut
    return out


class GrabCutRefiner:
    """The weight-free refiner (default)."""

    name = "grabcut"

    def refine(
        self, rgb: np.ndarray, mask: np.ndarray, positive_xy: Sequence[PointXY], negative_xy: Sequence[PointXY],
        *, exclude: np.ndarray | None = None, key: Any = None,
    ) -> np.ndarray:
        return grabcut_refine(rgb, mask, positive_xy, negative_xy, exclude=exclude)


class Sam2Refiner:
    """Click-to-refine with SAM 2: the clicks plus the current mask's box as the prompt.

    Wraps :class:`labeltool.propose.sam2_backend.Sam2Segmenter`; the image encoder runs once
    per frame (cached by ``key``), each refinement only decodes.
    """

    name = "sam2"

    def __init__(self, segmenter: Any) -> None:
        self.segmenter = segmenter
        self._key: Any = None

    @classmethod
    def from_pretrained(cls, model_id_or_dir: str, device: str = "auto") -> Sam2Refiner:
        from labeltool.propose.sam2_backend import Sam2Segmenter

        return cls(Sam2Segmenter.from_pretrained(model_id_or_dir, device))

    def refine(
        self,
        rgb: np.ndarray,
        mask: np.ndarray,
        positive_xy: Sequence[PointXY],
        negative_xy: Sequence[PointXY],
        *,
        exclude: np.ndarray | None = None,
        key: Any = None,
    ) -> np.ndarray:
        from labeltool.masks import mask_to_xyxy

        _check_inputs(rgb, mask)
        pos = check_points(positive_xy, rgb.shape[:2], kind="positive click")
        neg = check_points(negative_xy, rgb.shape[:2], kind="negative click")
        if not pos and not neg:
            raise RefineError("add at least one positive or negative click before refining")
        if key is None or key != self._key:
            self.segmenter.set_image(rgb)
            self._key = key
        box = mask_to_xyxy(mask) if mask.any() else None
        points = pos + neg
        labels = [1] * len(pos) + [0] * len(neg)
        out = self.segmenter.predict(box_xyxy=box, points_xy=points, point_labels=labels)
        return np.asarray(out, dtype=bool)


def refine_mask(
    rgb: np.ndarray,
    mask: np.ndarray,
    positive_xy: Sequence[PointXY] = (),
    negative_xy: Sequence[PointXY] = (),
    *,
    refiner: Refiner | None = None,
    exclude: np.ndarray | None = None,
) -> np.ndarray:
    """Refine ``mask`` from clicks with ``refiner`` (GrabCut when ``None``)."""
    return (refiner or GrabCutRefiner()).refine(rgb, mask, positive_xy, negative_xy, exclude=exclude)
