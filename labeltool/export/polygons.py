"""Masks ↔ single polygons, with the rasterisation ultralytics uses when it loads labels.

A YOLO-seg label row holds exactly one polygon per instance. A tool mask can have holes (the
gap between open jaws) or several parts (a shaft split by an occluding needle), so
:func:`mask_to_polygon` turns *every* ring of the mask into one vertex list:

- rings come from ``cv2.findContours(RETR_CCOMP)``: outer borders and hole borders, each
  traced through the centres of the mask's own border pixels;
- the largest outer ring is the base; every other ring (its holes, the other parts, islands
  inside holes) is spliced in at its closest vertex pair by a **zero-width bridge**: the
  polygon walks from base vertex ``a`` to ring vertex ``b``, around the ring, back to ``b``
  and returns to ``a`` along the same segment. A hole's bridge must run over mask pixels
  only: when the closest pair's segment crosses background (another hole, in a mask riddled
  with holes), the next-closest pairs are tried. Only where no straight in-mask bridge to a
  vertex exists (seen in random-noise masks, about 3 in 1,000; never in shape-like masks)
  is the closest one kept, and the background pixels it crosses are added;
- vertices are pixel centres ``(x + 0.5, y + 0.5)``, so scaling to any image size and the
  ``int32`` truncation ultralytics applies land on the intended pixel.

ultralytics rasterises a row with ``cv2.fillPoly`` (even-odd rule, edges filled; see
``ultralytics.data.utils.polygon2mask``). Under that rule a bridge's two coincident edges
cancel, a spliced hole ring stays empty, and the border pixels are filled, so the polygon
reproduces the mask exactly, except for the pixels a bridge between two *separate* parts
crosses (a one-pixel line over background). Property tests:
``tests/export/test_polygon_properties.py``. :func:`polygon_to_mask` is that rasterisation.

All coordinates here are pixels ``xy`` in the mask's frame; :func:`normalise_xy` maps them to
YOLO's ``[0, 1]`` (clipped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Ring:
    """One closed border of a mask: ``xy`` ``(N, 2)`` int pixel indices, outer or hole."""

    xy: np.ndarray
    is_hole: bool
    parent: int  # index of the enclosing outer ring for holes, -1 for outer rings

    @property
    def enclosed_area(self) -> float:
        import cv2

        return float(abs(cv2.contourArea(self.xy.astype(np.float32)))) + len(self.xy)


def mask_to_rings(mask: np.ndarray) -> list[Ring]:
    """Every outer and hole border of a ``(H, W)`` bool mask, in OpenCV's (stable) order."""
    import cv2

    if mask.ndim != 2:
        raise ValueError(f"mask must be a 2-D (H, W) array, got shape {mask.shape}")
    m = np.ascontiguousarray(mask.astype(np.uint8, copy=False))
    if not m.any():
        return []
    contours, hierarchy = cv2.findContours(m, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    rings = []
    for contour, (_next, _prev, _child, parent) in zip(contours, hierarchy[0]):
        rings.append(Ring(xy=contour[:, 0, :].astype(np.int64), is_hole=parent != -1, parent=int(parent)))
    return rings


def _closest_pair(a: np.ndarray, b: np.ndarray) -> tuple[int, int]:
    """Indices ``(i, j)`` minimising ``|a[i] - b[j]|`` (first such pair, deterministic)."""
    from scipy.spatial import cKDTree

    dist, j = cKDTree(b).query(a, k=1)
    i = int(np.argmin(dist))  # argmin returns the first minimum
    return i, int(j[i])


def _segment_pixels(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Every pixel ``(x, y)`` an 8-connected line from ``a`` to ``b`` can touch (both roundings at ties)."""
    n = int(np.abs(b - a).max())
    if n == 0:
        return a[None, :]
    points = a + (np.arange(n + 1)[:, None] / n) * (b - a)
    return np.concatenate([np.ceil(points - 0.5), np.floor(points + 0.5)]).astype(np.int64)


def _inside_pair(
    base: np.ndarray, ring: np.ndarray, inside: np.ndarray, *, k: int = 8, tries: int = 256
) -> tuple[int, int]:
    """The closest vertex pair whose segment stays on ``inside`` pixels (else the closest pair)."""
    from scipy.spatial import cKDTree

    first = _closest_pair(base, ring)

    def on_mask(i: int, j: int) -> bool:
        px = _segment_pixels(base[i], ring[j])
        return bool(inside[px[:, 1], px[:, 0]].all())

    if on_mask(*first):
        return first
    dist, idx = cKDTree(base).query(ring, k=min(k, len(base)))
    dist, idx = dist.reshape(len(ring), -1), idx.reshape(len(ring), -1)
    js = np.repeat(np.arange(len(ring)), dist.shape[1])
    order = np.lexsort((js, idx.ravel(), dist.ravel()))[:tries]  # by distance, then base, then ring index
    for c in order:
        if on_mask(int(idx.ravel()[c]), int(js[c])):
            return int(idx.ravel()[c]), int(js[c])
    return first


def _splice(base: np.ndarray, ring: np.ndarray, inside: np.ndarray | None = None) -> np.ndarray:
    """``base`` with ``ring`` joined in by a zero-width bridge at their closest vertices.

    With ``inside`` (the mask), the bridge is the closest one that runs over mask pixels only.
    """
    i, j = _closest_pair(base, ring) if inside is None else _inside_pair(base, ring, inside)
    rolled = np.roll(ring, -j, axis=0)
    return np.concatenate([base[: i + 1], rolled, rolled[:1], base[i:]], axis=0)


def rings_to_polygon(rings: list[Ring], mask: np.ndarray | None = None) -> np.ndarray | None:
    """Join rings into one vertex list (int pixel indices) by zero-width bridges.

    Order (deterministic): outer rings by enclosed area, largest first, each followed by its
    holes; each ring is bridged to the closest vertex of the polygon built so far (for a hole,
    given the ``mask`` the rings came from: the closest whose bridge stays on the mask).
    """
    if not rings:
        return None
    outers = sorted(
        (k for k, r in enumerate(rings) if not r.is_hole), key=lambda k: (-rings[k].enclosed_area, k)
    )
    order: list[int] = []
    for k in outers:
        order.append(k)
        order.extend(h for h, r in enumerate(rings) if r.is_hole and r.parent == k)
    order.extend(k for k in range(len(rings)) if k not in set(order))  # orphans, if any
    polygon = rings[order[0]].xy
    for k in order[1:]:
        polygon = _splice(polygon, rings[k].xy, mask if rings[k].is_hole else None)
    return polygon


def mask_to_polygon(
    mask: np.ndarray, box_xyxy: tuple[float, float, float, float] | None = None
) -> np.ndarray | None:
    """One polygon ``(N, 2)`` float pixel-centre ``xy`` (``N >= 3``) for a mask, ``None`` if empty.

    Holes and separate parts are kept, joined by zero-width bridges (see the module notes).
    Tiny masks whose border has fewer than 3 vertices repeat their last vertex, so the row
    still has the 3 points YOLO needs and rasterises to the same pixels. ``box_xyxy``, the
    mask's tight box when known, only makes it faster (the contours are traced in that crop).
    """
    if box_xyxy is None:
        return crop_to_polygon(mask, (0, 0))
    x0, y0, x1, y1 = (int(v) for v in box_xyxy)
    return crop_to_polygon(mask[y0:y1, x0:x1], (x0, y0))


def crop_to_polygon(crop: np.ndarray, origin_xy: tuple[int, int]) -> np.ndarray | None:
    """:func:`mask_to_polygon` of a mask given as its crop at ``origin_xy`` (the rest empty)."""
    polygon = rings_to_polygon(mask_to_rings(crop), crop)
    if polygon is None:
        return None
    if len(polygon) < 3:
        polygon = np.concatenate([polygon, np.repeat(polygon[-1:], 3 - len(polygon), axis=0)])
    return polygon.astype(np.float64) + np.array([origin_xy[0] + 0.5, origin_xy[1] + 0.5])


def polygon_to_crop(
    polygon_xy: np.ndarray, size_hw: tuple[int, int], box_xyxy: tuple[float, float, float, float] | None = None
) -> tuple[np.ndarray, tuple[int, int]]:
    """Rasterise as :func:`polygon_to_mask`, but only the window holding the polygon and ``box_xyxy``.

    Returns ``(crop, (x0, y0))``: the crop equals ``polygon_to_mask(...)[y0:y0 + h, x0:x0 + w]``
    and the full mask is empty outside it.
    """
    import cv2

    h, w = size_hw
    pts = np.asarray(polygon_xy, dtype=np.float64).reshape(-1, 2).astype(np.int32)
    lo, hi = pts.min(axis=0), pts.max(axis=0) + 1
    if box_xyxy is not None:
        lo = np.minimum(lo, [int(box_xyxy[0]), int(box_xyxy[1])])
        hi = np.maximum(hi, [int(np.ceil(box_xyxy[2])), int(np.ceil(box_xyxy[3]))])
    x0, y0 = int(max(lo[0], 0)), int(max(lo[1], 0))
    x1, y1 = int(min(hi[0], w)), int(min(hi[1], h))
    out = np.zeros((max(y1 - y0, 0), max(x1 - x0, 0)), dtype=np.uint8)
    if out.size:
        cv2.fillPoly(out, [(pts - np.array([x0, y0], dtype=np.int32)).reshape(-1, 1, 2)], color=1)
    return out.astype(bool), (x0, y0)


def polygon_to_mask(polygon_xy: np.ndarray, size_hw: tuple[int, int]) -> np.ndarray:
    """Rasterise pixel ``xy`` vertices as ultralytics does (``int32`` truncation, ``fillPoly``)."""
    import cv2

    h, w = size_hw
    out = np.zeros((h, w), dtype=np.uint8)
    pts = np.asarray(polygon_xy, dtype=np.float64).reshape(-1, 2)
    if len(pts):
        cv2.fillPoly(out, [pts.astype(np.int32).reshape(-1, 1, 2)], color=1)
    return out.astype(bool)


def normalise_xy(xy: np.ndarray, size_wh: tuple[int, int]) -> np.ndarray:
    """Pixel ``xy`` → YOLO-normalised ``xy`` in ``[0, 1]`` (values outside are clipped)."""
    w, h = size_wh
    out = np.asarray(xy, dtype=np.float64).reshape(-1, 2) / np.array([w, h], dtype=np.float64)
    return np.clip(out, 0.0, 1.0)


def denormalise_xy(xy_norm: np.ndarray, size_wh: tuple[int, int]) -> np.ndarray:
    """YOLO-normalised ``xy`` → pixel ``xy`` (what ultralytics does before rasterising)."""
    w, h = size_wh
    return np.asarray(xy_norm, dtype=np.float64).reshape(-1, 2) * np.array([w, h], dtype=np.float64)


def external_polygons(mask: np.ndarray) -> list[np.ndarray]:
    """Outer borders only, one ``(N, 2)`` int polygon each: the route most converters take.

    ``ultralytics.data.converter.convert_coco`` and supervision's polygon export trace only
    ``RETR_EXTERNAL`` contours, so holes are filled in. Used as the baseline in the fidelity
    benchmark; labeltool's own export uses :func:`mask_to_polygon`.
    """
    import cv2

    m = np.ascontiguousarray(mask.astype(np.uint8, copy=False))
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [c[:, 0, :].astype(np.int64) for c in contours]
