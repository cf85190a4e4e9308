"""Mask helpers: COCO compressed RLE (pycocotools), boxes and areas.

Conventions used everywhere in labeltool:

- a mask is a ``(H, W)`` boolean or ``{0, 1}`` uint8 array, row-major in memory;
- ``rle`` is a COCO compressed RLE dict ``{"size": [H, W], "counts": str}``; the counts
  are always a ``str`` (never ``bytes``) so they serialise to JSON and SQL text as is;
- boxes are ``xyxy`` floats in pixels with exclusive right/bottom edges, i.e. a single
  pixel at (x=3, y=5) has the box ``(3, 5, 4, 6)``.
"""

from __future__ import annotations

from functools import lru_cache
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


def rle_runs(counts: str) -> np.ndarray:
    """The run lengths of a compressed COCO RLE string (``int64``), decoded without the mask.

    Same format as pycocotools' ``rleFrString``: 6-bit groups offset by 48, a continuation
    bit, sign extension, and runs after the second stored as deltas to the run two before.
    Raises ``ValueError`` for characters outside that alphabet or a cut-off string.
    """
    try:
        raw = counts.encode("ascii")
    except UnicodeEncodeError:
        raise ValueError("rle counts hold non-ASCII characters; they are not a COCO compressed RLE "
                         "(re-encode the mask with mask_to_rle())") from None
    c = np.frombuffer(raw, dtype=np.uint8).astype(np.int64) - 48
    if c.size == 0:
        return np.zeros(0, dtype=np.int64)
    if c.min() < 0 or c.max() > 63:
        raise ValueError("rle counts hold characters outside the COCO RLE alphabet ('0'..'o'); "
                         "re-encode the mask with mask_to_rle()")
    more = (c & 0x20) != 0
    if more[-1]:
        raise ValueError(
            "rle counts end in the middle of a run length (cut off); re-encode the mask with mask_to_rle()"
        )
    ends = np.flatnonzero(~more)
    starts = np.empty_like(ends)
    starts[0] = 0
    starts[1:] = ends[:-1] + 1
    lengths = ends - starts + 1
    if lengths.max() > 7:  # 35 bits: more than any image has pixels
        raise ValueError("rle counts hold a run length too large for any image; re-encode the mask with mask_to_rle()")
    first = np.zeros(c.size, dtype=np.int64)  # index of the first character of each character's group
    first[starts] = starts
    shift = 5 * (np.arange(c.size) - np.maximum.accumulate(first))
    x = np.add.reduceat((c & 0x1F) << shift, starts)
    negative = (c[ends] & 0x10) != 0
    x[negative] |= np.left_shift(np.int64(-1), 5 * lengths[negative])
    x[1::2] = np.cumsum(x[1::2])  # run m > 2 is stored as run m - 2 plus a delta
    x[2::2] = np.cumsum(x[2::2])
    return x


@lru_cache(maxsize=8192)
def _runs_total_min(counts: str) -> tuple[int, int]:
    """``(sum, min)`` of the run lengths: a record copied with changes re-checks its RLE for free."""
    runs = rle_runs(counts)
    return int(runs.sum()), int(runs.min()) if runs.size else 0


def check_rle(rle: Any) -> None:
    """Raise ``ValueError`` unless ``rle`` is a well-formed compressed RLE whose runs fill its size.

    Catches an RLE with the counts of another mask size, corrupt or cut-off counts, and a
    malformed ``size``, none of which pycocotools reports reliably (a short string decodes
    to garbage pixels).
    """
    if not isinstance(rle, dict) or "size" not in rle or "counts" not in rle:
        raise ValueError("rle must be a COCO RLE dict with 'size' and 'counts'")
    size = rle["size"]
    if (not isinstance(size, (list, tuple)) or len(size) != 2
            or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in size)):
        raise ValueError(f"rle size must be [height, width] as two integers, got {size!r}; use mask_to_rle()")
    h, w = int(size[0]), int(size[1])
    if h <= 0 or w <= 0:
        raise ValueError(f"rle size must be positive, got {list(size)}; use the frame's [height, width]")
    if not isinstance(rle["counts"], str):
        raise ValueError("rle counts must be a str (compressed RLE); use mask_to_rle()")
    total, smallest = _runs_total_min(rle["counts"])
    if smallest < 0:
        raise ValueError(
            "rle counts decode to a negative run length; they are corrupt (re-encode the mask with mask_to_rle())"
        )
    if total != h * w:
        raise ValueError(
            f"rle counts cover {total} pixels but its size {h}x{w} has {h * w}; the counts belong to "
            "a mask of another size: re-encode the mask at the frame size with mask_to_rle()"
        )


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


@lru_cache(maxsize=1024)
def _runs_of_counts(counts: str) -> tuple[np.ndarray, np.ndarray]:
    runs = rle_runs(counts)
    ends, values = np.cumsum(runs), (np.arange(runs.size) & 1).astype(bool)
    ends.flags.writeable = values.flags.writeable = False  # shared by every caller of the same RLE
    return ends, values


def _runs_of(rle: RLE) -> tuple[np.ndarray, np.ndarray]:
    """``(ends, values)``: the exclusive end (column-major pixel index) and value of each run."""
    return _runs_of_counts(rle["counts"])


def rle_contains(rle: RLE, xy: tuple[float, float]) -> bool:
    """Whether pixel ``xy`` (``int`` of each coordinate) is on the mask, without decoding it."""
    h, w = int(rle["size"][0]), int(rle["size"][1])
    x, y = int(xy[0]), int(xy[1])
    if not (0 <= x < w and 0 <= y < h):
        return False
    ends, values = _runs_of(rle)
    k = int(np.searchsorted(ends, x * h + y, side="right"))
    return bool(values[k]) if k < values.size else False


def rle_to_crop(rle: RLE, box_xyxy: tuple[float, float, float, float]) -> np.ndarray:
    """The ``(y1 - y0, x1 - x0)`` bool mask inside ``box_xyxy`` (int pixel edges), decoded from the
    runs of those columns only (a tool's box is a fraction of the frame)."""
    h = int(rle["size"][0])
    x0, y0, x1, y1 = (int(v) for v in box_xyxy)
    ends, values = _runs_of(rle)
    start, stop = x0 * h, x1 * h  # the box's columns, column-major
    lengths = np.clip(ends, start, stop) - np.clip(ends - np.diff(ends, prepend=0), start, stop)
    columns = np.repeat(values, lengths).reshape(x1 - x0, h)
    return np.ascontiguousarray(columns.T[y0:y1])


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two same-shape bool (or 0/1) masks; two empty masks agree (1.0).

    Counts without building the union mask (``|A| + |B| - |A & B|``), so it is cheap enough for
    per-frame flags in proposers."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    inter = np.count_nonzero(a & b)
    union = np.count_nonzero(a) + np.count_nonzero(b) - inter
    return float(inter / union) if union else 1.0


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
