"""Mask helpers: COCO compressed RLE (pycocotools), boxes and areas.

Conventions used everywhere in labeltool:

- a mask is a ``(H, W)`` boolean or ``{0, 1}`` uint8 array, row-major in memory;
- ``rle`` is a COCO compressed RLE dict ``{"size": [H, W], "counts": str}``; the counts
  are always a ``str`` (never ``bytes``) so they serialise to JSON and SQL text as is;
- boxes are ``xyxy`` floats in pixels with exclusive right/bottom edges, i.e. a single
  pixel at (x=3, y=5) has the box ``(3, 5, 4, 6)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pycocotools import mask as coco_mask

RLE = dict[str, Any]


def _as_uint8_fortran(mask: np.ndarray) -> np.ndarray:
    if mask.ndim != 2:
        raise ValueError(f"mask must be a 2-D (H, W) array, got shape {mask.shape}")
    if mask.dtype != np.bool_ and mask.dtype != np.uint8:
        raise ValueError(
            f"mask must be bool or uint8 with values 0/1, got dtype {mask.dtype}; "
            "convert with mask > 0 first"
        )
    if mask.dtype == np.uint8 and mask.size and mask.max() > 1:
        raise ValueError("uint8 mask must hold only 0 and 1; convert with (mask > 0)")
    return np.asfortranarray(mask.astype(np.uint8, copy=False))


def mask_to_rle(mask: np.ndarray) -> RLE:
    """Encode a ``(H, W)`` mask as COCO compressed RLE with ``str`` counts."""
    rle = coco_mask.encode(_as_uint8_fortran(mask))
    counts = rle["counts"]
    return {
        "size": [int(rle["size"][0]), int(rle["size"][1])],
        "counts": counts.decode("ascii") if isinstance(counts, bytes) else counts,
    }


def _rle_for_coco(rle: RLE) -> dict[str, Any]:
    counts = rle["counts"]
    if isinstance(counts, str):
        counts = counts.encode("ascii")
    return {"size": [int(rle["size"][0]), int(rle["size"][1])], "counts": counts}


def rle_to_mask(rle: RLE) -> np.ndarray:
    """Decode a COCO RLE into a ``(H, W)`` bool mask."""
    return coco_mask.decode(_rle_for_coco(rle)).astype(bool)


def rle_area(rle: RLE) -> int:
    """Pixel count of the mask, without decoding."""
    return int(coco_mask.area(_rle_for_coco(rle)))


def empty_rle(size_hw: tuple[int, int]) -> RLE:
    return mask_to_rle(np.zeros(size_hw, dtype=bool))


def mask_to_xyxy(mask: np.ndarray) -> tuple[float, float, float, float] | None:
    """Tight box around the ``True`` pixels, or ``None`` for an empty mask."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))


def rle_to_xyxy(rle: RLE) -> tuple[float, float, float, float] | None:
    if rle_area(rle) == 0:
        return None
    x, y, w, h = coco_mask.toBbox(_rle_for_coco(rle)).tolist()
    return (float(x), float(y), float(x + w), float(y + h))


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two masks; two empty masks agree perfectly (1.0)."""
    union = np.logical_or(a, b).sum()
    if union == 0:
        return 1.0
    return float(np.logical_and(a, b).sum() / union)


def rle_iou(a: RLE, b: RLE) -> float:
    """IoU of two RLEs without decoding (two empty masks give 1.0)."""
    if rle_area(a) == 0 and rle_area(b) == 0:
        return 1.0
    return float(coco_mask.iou([_rle_for_coco(a)], [_rle_for_coco(b)], [0])[0][0])


def resize_mask(mask: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of a bool mask to ``size_hw``."""
    import cv2

    h, w = size_hw
    if mask.shape == (h, w):
        return mask.astype(bool)
    out = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
    return out.astype(bool)
