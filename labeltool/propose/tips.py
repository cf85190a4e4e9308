"""Tooltip pixel from a tool mask: the paper's rule and the default ``front`` rule (pure).

Both take a ``(H, W)`` bool mask and the tool (``"left"`` / ``"right"``) and return the tip
``(x, y)`` in pixels, or ``None`` for an empty mask.

``paper`` — as the paper states it: the right tool's tip is its top-left mask pixel and
the left tool's its bottom-right pixel. "Top-left" is read as the pixel nearest the
image's top-left corner (smallest ``x + y``), "bottom-right" as the largest ``x + y``.

``front`` (the default) follows the instrument instead of the image axes:

1. **Entry**: where the mask touches the frame border (the shaft comes in through it);
   the mean of those border pixels. When the field of view is smaller than the frame
   (letterbox bars, a circular field), ``edge`` marks where tools enter instead. A mask
   that touches neither enters from the tool's own side (left tool: top-left corner,
   right tool: top-right corner).
2. **Body and wrist**: the *body* is the mask opened with a disk of ``body_frac`` of its
   widest radius (the shaft and clevis without jaws or wire). Its principal axis, pointed
   away from the entry, is the shaft axis; the principal axis of the body's last
   ``distal_px`` along it is the wrist axis, about which the two jaws are symmetric.
3. **Front profile**: across the wrist axis (1 px bins), the farthest extent of the mask
   along it, within ``front_px`` of the farthest point. One peak = closed jaws: the tip
   is the mean of the pixels within ``band_px`` of the front. Two peaks separated by a
   notch of at least ``notch_px`` and at most ``prong_tol_px`` apart in reach = open
   jaws: the tip is the midpoint between the two jaw ends, which is where the kinematic
   tooltip (the jaws' midpoint) lies.

Lengths are given for 640-pixel-wide frames and scale with the frame width.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Tip = tuple[float, float]
REFERENCE_WIDTH = 640.0


def paper_tip(mask: np.ndarray, tool: str, edge: np.ndarray | None = None) -> Tip | None:
    """Right tool: pixel with the smallest ``x + y``; left tool: the largest."""
    ys, xs = _nonzero(mask)
    if xs.size == 0:
        return None
    s = xs.astype(np.int64) + ys
    i = int(np.argmin(s)) if tool == "right" else int(np.argmax(s))
    return (float(xs[i]), float(ys[i]))


def entry_xy(mask: np.ndarray, tool: str, edge: np.ndarray | None = None) -> np.ndarray:
    """Mean of the mask's border pixels (with ``edge``, an ``(H, W)`` bool entry edge: of its
    widest stretch of pixels on the edge); the tool's top corner if it touches neither."""
    h, w = mask.shape
    if edge is not None:
        import cv2

        touch = (mask & edge).astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(touch, connectivity=8)
        if n > 1:  # the widest contact: thread or a needle touching the edge elsewhere is not the entry
            ys, xs = np.nonzero(lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA])))
            return np.array([xs.mean(), ys.mean()], dtype=np.float64)
    top, bottom = np.nonzero(mask[0])[0], np.nonzero(mask[-1])[0]
    left, right = np.nonzero(mask[:, 0])[0], np.nonzero(mask[:, -1])[0]
    px = np.concatenate([top, bottom, np.zeros(len(left)), np.full(len(right), w - 1.0)])
    py = np.concatenate([np.zeros(len(top)), np.full(len(bottom), h - 1.0), left, right])
    if px.size:
        return np.array([px.mean(), py.mean()], dtype=np.float64)
    return np.array([0.0, 0.0]) if tool == "left" else np.array([w - 1.0, 0.0])


def _nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` within the mask's bounding box (much faster for small masks)."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return rows, cols
    y0, x0 = int(rows[0]), int(cols[0])
    ys, xs = np.nonzero(mask[y0:int(rows[-1]) + 1, x0:int(cols[-1]) + 1])
    return ys + y0, xs + x0


def major_axis(points: np.ndarray) -> np.ndarray:
    """Unit direction of largest spread of ``(N, 2)`` points (sign arbitrary)."""
    centred = points - points.mean(0)
    cov = centred.T @ centred / max(len(points) - 1, 1)
    _, vecs = np.linalg.eigh(cov)
    return vecs[:, 1]


def front_tip(
    mask: np.ndarray,
    tool: str,
    *,
    body_frac: float = 0.25,
    distal_px: float = 60.0,
    front_px: float = 40.0,
    band_px: float = 4.0,
    notch_px: float = 4.0,
    prong_tol_px: float = 35.0,
    min_gap_px: float = 4.0,
    max_reach: float | None = 3.5,
    edge: np.ndarray | None = None,
) -> Tip | None:
    """The default rule (see the module docstring)."""
    ys, xs = _nonzero(mask)
    if xs.size == 0:
        return None
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    if xs.size < 3:
        return (float(pts[:, 0].mean()), float(pts[:, 1].mean()))
    scale = mask.shape[1] / REFERENCE_WIDTH
    entry = entry_xy(mask, tool, edge)
    body = _body(mask, ys, xs, body_frac)
    axis = major_axis(body if len(body) >= 3 else pts)
    if (pts.mean(0) - entry) @ axis < 0:
        axis = -axis
    # Wrist: the distal part of the body (shaft end + clevis), whose axis the jaws straddle.
    along = (body - entry) @ axis
    distal = along > along.max() - distal_px * scale
    wrist = major_axis(body[distal]) if distal.sum() >= 3 else axis
    if wrist @ axis < 0:
        wrist = -wrist
    normal = np.array([-wrist[1], wrist[0]])
    a = (pts - entry) @ wrist
    b = (pts - entry) @ normal
    cand = pts
    if max_reach is not None:  # jaws reach a few shaft radii past the clevis; thread or wire beyond is not the tip
        shaft, r_max = _body(mask, ys, xs, 0.6, with_radius=True)
        if len(shaft) >= 3:
            limit = float(((shaft - entry) @ wrist).max()) + max_reach * r_max
            inside = a <= limit
            if inside.sum() >= 3:
                a, b, cand = a[inside], b[inside], cand[inside]
    near_front = a > a.max() - front_px * scale
    a, b, cand = a[near_front], b[near_front], cand[near_front]
    bins = np.floor(b).astype(np.int64)
    bins -= bins.min()
    front = np.full(int(bins.max()) + 1, -np.inf)
    np.maximum.at(front, bins, a)
    second = _second_prong(front, notch_px * scale, prong_tol_px * scale, max(1, int(round(min_gap_px * scale))))
    if second is not None:
        first = int(np.argmax(front))
        ends = [cand[bins == k][int(np.argmax(a[bins == k]))] for k in (first, second)]
        mid = 0.5 * (ends[0] + ends[1])
        return (float(mid[0]), float(mid[1]))
    near = cand[a > a.max() - band_px * scale]
    return (float(near[:, 0].mean()), float(near[:, 1].mean()))


def _body(mask: np.ndarray, ys: np.ndarray, xs: np.ndarray, body_frac: float, with_radius: bool = False):
    """The mask without its thin parts (jaws, wire) as ``(N, 2)`` xy points (and the widest
    radius with ``with_radius``)."""
    import cv2

    y0, x0 = int(ys.min()), int(xs.min())
    sub = np.zeros((int(ys.max()) - y0 + 3, int(xs.max()) - x0 + 3), np.uint8)
    sub[ys - y0 + 1, xs - x0 + 1] = 1
    r_max = float(cv2.distanceTransform(sub, cv2.DIST_L2, 3).max())
    d = max(3, int(round(body_frac * r_max)) | 1)
    body = cv2.morphologyEx(sub, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d)))
    if not body.any():
        body = sub
    by, bx = np.nonzero(body)
    pts = np.stack([bx + x0 - 1, by + y0 - 1], axis=1).astype(np.float64)
    return (pts, r_max) if with_radius else pts


def _second_prong(front: np.ndarray, notch: float, tol: float, min_gap: int) -> int | None:
    """Index of a second local maximum of ``front`` separated from the first by a notch."""
    first = int(np.argmax(front))
    best = None
    n = len(front)
    for k in range(n):
        if abs(k - first) < min_gap or not np.isfinite(front[k]) or front[k] < front[first] - tol:
            continue
        if (k > 0 and front[k] < front[k - 1]) or (k < n - 1 and front[k] < front[k + 1]):
            continue
        lo, hi = sorted((first, k))
        between = front[lo + 1:hi]
        valley = float(np.min(np.where(np.isfinite(between), between, -1e9))) if between.size else front[k]
        if valley <= min(front[first], front[k]) - notch and (best is None or front[k] > front[best]):
            best = k
    return best


TIP_RULES: dict[str, Callable[..., Tip | None]] = {"front": front_tip, "paper": paper_tip}
DEFAULT_TIP_RULE = "front"


def mask_to_tip_xy(mask: np.ndarray, tool: str, rule: str = DEFAULT_TIP_RULE,
                   edge: np.ndarray | None = None) -> Tip | None:
    """Tip of ``tool`` from its mask by the named rule (``front`` or ``paper``); ``edge``
    (``(H, W)`` bool) is where tools enter when the field of view is not the whole frame."""
    try:
        fn = TIP_RULES[rule]
    except KeyError:
        raise ValueError(f"unknown tip rule {rule!r}; choose one of {', '.join(TIP_RULES)}") from None
    return fn(mask, tool, edge=edge)
