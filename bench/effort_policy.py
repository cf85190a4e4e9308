"""The scripted resident's policy: what to do next on one tool, from what the page saved (pure).

The resident sees the label the store holds and knows the truth (the synthetic ground truth,
read only to decide). One rule for every condition of ``bench_effort`` (from scratch, classical,
propagation, learned), applied to one tool at a time:

1. **Absent tool** (no ground-truth pixel): an empty mask is accepted (the store records it
   absent), anything else is marked **Absent** (``x``).
2. **Good enough**: mask IoU with the truth ≥ :data:`IOU_OK` and the tip within
   :data:`TIP_OK_PX` of the true tip (when the true tip is visible) → **Accept** (``a``).
3. **Tip off** but the mask good → one **tip click** on the true tip pixel (Review tab).
4. **Start over**: more than half of the mask is wrong (precision < :data:`START_OVER_PRECISION`)
   → **Absent** clears it (one action: the cheapest way to remove a mask that is mostly
   wrong), and the tool is drawn from an empty mask.
5. Otherwise **one stroke** on the largest error region (8-connected; missed pixels: the
   brush, extra pixels: the eraser), the cheapest fix the page offers: the stroke follows
   the region's skeleton (its longest path) and its size is chosen, among
   :data:`STROKE_SIZES`, to maximise the pixels it puts right minus those it puts wrong, by
   the brush model below. Painting inside the truth never hurts a brush stroke, erasing
   outside it never hurts an eraser stroke, so the stroke may spill there freely.

Refine points are not part of the rule: a + or − point and **Refine** cost two actions and
their outcome cannot be predicted from the mask, while one stroke costs one action and its
outcome can (see :func:`stroke_pixels`). Every step above is one action; the resident repeats
until it accepts, or stops at :data:`MAX_ACTIONS` actions on the tool (the bench then fails:
effort only counts for a good label).

**Brush model** (the painter, ``static/painter.js``: a round pen ``2 * size`` px wide on a
canvas, thresholded at half coverage): a stroke through pixel centres ``p0..pn`` paints every
pixel whose centre lies closer than ``size`` to the polyline. Pixel ``(x, y)`` has its centre
at ``(x, y)``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

IOU_OK = 0.95
TIP_OK_PX = 3.0
START_OVER_PRECISION = 0.5
MAX_ACTIONS = 30
STROKE_SIZES = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32)  # radii; the painter's pens are twice as wide
MAX_STROKE_VERTICES = 16


@dataclass(frozen=True)
class Accept:
    tool: str
    kind: str = "accept"


@dataclass(frozen=True)
class Absent:
    tool: str
    kind: str = "absent"


@dataclass(frozen=True)
class TipClick:
    tool: str
    xy: tuple[int, int]
    kind: str = "tip"


@dataclass(frozen=True)
class Stroke:
    tool: str
    eraser: bool
    size: int
    points_xy: tuple[tuple[float, float], ...]  # pixel centres, image coordinates
    predicted_gain_px: int = 0

    @property
    def kind(self) -> str:
        return "eraser" if self.eraser else "brush"


Action = Accept | Absent | TipClick | Stroke


@dataclass(frozen=True)
class Judgement:
    """How the saved label compares with the truth."""

    present: bool
    iou: float
    tip_px: float | None  # None: the true tip is hidden or outside the frame (not judged)
    good: bool


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def judge(mask: np.ndarray, tip_xy: tuple[float, float] | None, truth: np.ndarray,
          truth_tip_xy: tuple[float, float] | None) -> Judgement:
    """Whether a saved label meets the policy's thresholds (absent tools: an empty mask)."""
    present = bool(truth.any())
    iou = mask_iou(mask, truth)
    if not present:
        return Judgement(False, iou, None, not mask.any())
    tip = None
    if truth_tip_xy is not None:
        tip = math.inf if tip_xy is None else math.hypot(tip_xy[0] - truth_tip_xy[0], tip_xy[1] - truth_tip_xy[1])
    return Judgement(True, iou, tip, iou >= IOU_OK and (tip is None or tip <= TIP_OK_PX))


def next_action(tool: str, mask: np.ndarray, tip_xy: tuple[float, float] | None, truth: np.ndarray,
                truth_tip_xy: tuple[float, float] | None) -> Action:
    """The policy's next step on one tool (see the module docstring)."""
    mask, truth = mask.astype(bool), truth.astype(bool)
    j = judge(mask, tip_xy, truth, truth_tip_xy)
    if not j.present:
        return Accept(tool) if not mask.any() else Absent(tool)
    if j.good:
        return Accept(tool)
    if j.iou >= IOU_OK:
        h, w = truth.shape
        x, y = truth_tip_xy  # the tip is what is off
        return TipClick(tool, (int(min(max(round(x), 0), w - 1)), int(min(max(round(y), 0), h - 1))))
    n = np.count_nonzero(mask)
    if n and np.count_nonzero(mask & truth) < START_OVER_PRECISION * n:
        return Absent(tool)
    return best_stroke(tool, mask, truth)


# -- strokes ---------------------------------------------------------------------------------
def stroke_pixels(shape_hw: tuple[int, int], points_xy: tuple[tuple[float, float], ...] | list, size: float,
                  ) -> tuple[tuple[slice, slice], np.ndarray]:
    """What a stroke paints, by the brush model: ``(box, painted)`` with ``painted`` the box's pixels."""
    pts = np.asarray(points_xy, np.float64).reshape(-1, 2)
    h, w = shape_hw
    x0, y0 = max(int(math.floor(pts[:, 0].min() - size)), 0), max(int(math.floor(pts[:, 1].min() - size)), 0)
    x1, y1 = min(int(math.ceil(pts[:, 0].max() + size)) + 1, w), min(int(math.ceil(pts[:, 1].max() + size)) + 1, h)
    ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float64)
    best = np.full(ys.shape, np.inf)
    segments = list(zip(pts[:-1], pts[1:])) or [(pts[0], pts[0])]
    for a, b in segments:
        d = b - a
        length2 = float(d @ d)
        t = np.zeros_like(xs) if length2 == 0 else np.clip(((xs - a[0]) * d[0] + (ys - a[1]) * d[1]) / length2, 0, 1)
        best = np.minimum(best, (xs - a[0] - t * d[0]) ** 2 + (ys - a[1] - t * d[1]) ** 2)
    return (slice(y0, y1), slice(x0, x1)), best < size * size


def _gain(mask: np.ndarray, truth: np.ndarray, points, size: int, eraser: bool) -> int:
    box, painted = stroke_pixels(mask.shape, points, size)
    m, t = mask[box], truth[box]
    if eraser:
        return int(np.count_nonzero(painted & m & ~t)) - int(np.count_nonzero(painted & m & t))
    return int(np.count_nonzero(painted & ~m & t)) - int(np.count_nonzero(painted & ~m & ~t))


def _longest_path(skeleton: np.ndarray) -> list[tuple[int, int]]:
    """The longest shortest path (in 8-connected steps) through a skeleton, as ``(y, x)``."""
    pix = list(zip(*np.nonzero(skeleton)))
    if len(pix) <= 2:
        return pix
    members = set(pix)

    def far(start):
        prev = {start: None}
        queue, last = deque([start]), start
        while queue:
            last = cur = queue.popleft()
            y, x = cur
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    nb = (y + dy, x + dx)
                    if nb in members and nb not in prev:
                        prev[nb] = cur
                        queue.append(nb)
        return last, prev

    a, _ = far(pix[0])
    b, prev = far(a)
    path = [b]
    while prev[path[-1]] is not None:
        path.append(prev[path[-1]])
    return path


def _simplify(points: list[tuple[float, float]], tol: float = 0.75) -> list[tuple[float, float]]:
    """Douglas-Peucker, then evenly thinned to at most MAX_STROKE_VERTICES vertices."""
    if len(points) <= 2:
        return points
    import cv2

    approx = cv2.approxPolyDP(np.asarray(points, np.float32).reshape(-1, 1, 2), tol, False).reshape(-1, 2)
    out = [tuple(map(float, p)) for p in approx]
    if len(out) > MAX_STROKE_VERTICES:
        idx = np.linspace(0, len(out) - 1, MAX_STROKE_VERTICES).round().astype(int)
        out = [out[i] for i in idx]
    return out


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of the runs of True in a 1-D array."""
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def region_stroke(tool: str, mask: np.ndarray, truth: np.ndarray, region: np.ndarray, eraser: bool) -> Stroke:
    """The best single stroke along ``region``'s skeleton (size and stretch by predicted gain)."""
    from scipy import ndimage
    from skimage.morphology import skeletonize

    safe = ~truth if eraser else truth  # where the stroke may spill without harm
    clearance = ndimage.distance_transform_edt(safe)
    ys, xs = np.nonzero(region)
    box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
    skel = skeletonize(region[box])
    if not skel.any():
        skel = region[box]
    path = [(y + box[0].start, x + box[1].start) for y, x in _longest_path(skel)]
    room = np.array([clearance[y, x] for y, x in path])
    best: Stroke | None = None
    for size in STROKE_SIZES:
        if best is not None and size > 2 * room.max() + 2:
            break
        for start, stop in _runs(room + 1.0 >= size) or [(0, len(path))]:
            pts = _simplify([(float(x), float(y)) for y, x in path[start:stop]])
            gain = _gain(mask, truth, pts, size, eraser)
            if best is None or gain > best.predicted_gain_px:
                best = Stroke(tool, eraser, size, tuple(pts), gain)
    return best


def best_stroke(tool: str, mask: np.ndarray, truth: np.ndarray) -> Stroke:
    """One brush or eraser stroke on the largest error region (the next region if it cannot gain)."""
    from scipy import ndimage

    regions = []
    for eraser, wrong in ((False, truth & ~mask), (True, mask & ~truth)):
        labels, n = ndimage.label(wrong, structure=np.ones((3, 3), bool))
        if n:
            sizes = np.bincount(labels.ravel())[1:]
            regions += [(int(sizes[i]), eraser, labels == i + 1) for i in np.argsort(-sizes)[:3]]
    regions.sort(key=lambda r: -r[0])
    fallback = None
    for _, eraser, region in regions:
        stroke = region_stroke(tool, mask, truth, region, eraser)
        if stroke.predicted_gain_px > 0:
            return stroke
        fallback = fallback or stroke
    if fallback is None:
        raise ValueError("the mask equals the truth: there is nothing to stroke")
    return fallback
