"""From Florence-2's boxes to at most one tightest-fit box per tool (pure functions).

The paper keeps "a single tightest-fit box for each left and right tool". The rule, in
order (all boxes ``xyxy`` pixels):

1. **Size**: boxes smaller than ``min_area_frac`` of the frame (specks, the needle tip) or
   larger than ``max_area_frac`` (the whole scene) are dropped.
2. **Merged boxes**: a box that contains two other boxes which barely overlap each other
   (IoU < ``dup_iou``) is the model boxing both tools at once and is dropped. A single
   remaining box that spans more than ``merge_width_frac`` of the frame width and touches
   both side borders is also treated as a merge: both tools are reported missing for that
   frame (the proposer then falls back on the previous frame's boxes).
3. **Tightest fit**: of boxes that cover the same object (IoU ≥ ``dup_iou``, or the smaller
   lies ≥ ``contain_frac`` inside the larger) the smallest one is kept.
4. **More than two left**: boxes touching the frame border (instruments enter from it)
   rank first, then larger boxes; the best two are kept.
5. **Left / right**: with two boxes, the one whose centre is further left in the image is
   the left tool. With one box and both tools boxed in the previous frame, it belongs to
   the tool whose previous box centre is nearer; with one tool boxed before, to that tool
   if the boxes overlap or their centres lie within a quarter of the frame width;
   otherwise to the side of the frame its centre lies in.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class BoxRules:
    min_area_frac: float = 0.002
    max_area_frac: float = 0.6
    dup_iou: float = 0.5
    contain_frac: float = 0.85
    merge_width_frac: float = 0.75
    border_px: float = 3.0


@dataclass
class ToolBoxes:
    """The chosen box per tool (``None`` = no box) and why other boxes were dropped."""

    boxes: dict[str, Box | None]
    dropped: dict[str, int] = field(default_factory=dict)

    def drop(self, reason: str, n: int = 1) -> None:
        if n:
            self.dropped[reason] = self.dropped.get(reason, 0) + n


def box_area(b: Box) -> float:
    return max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1])


def box_intersection(a: Box, b: Box) -> float:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return max(0.0, w) * max(0.0, h)


def box_iou(a: Box, b: Box) -> float:
    inter = box_intersection(a, b)
    union = box_area(a) + box_area(b) - inter
    return inter / union if union > 0 else 0.0


def box_inside_frac(inner: Box, outer: Box) -> float:
    """Fraction of ``inner``'s area lying inside ``outer``."""
    area = box_area(inner)
    return box_intersection(inner, outer) / area if area > 0 else 0.0


def box_center(b: Box) -> tuple[float, float]:
    return (0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]))


def touches_border(b: Box, size_wh: tuple[int, int], border_px: float) -> bool:
    w, h = size_wh
    return b[0] <= border_px or b[1] <= border_px or b[2] >= w - border_px or b[3] >= h - border_px


def _is_merge(big: Box, others: list[Box], rules: BoxRules) -> bool:
    inside = [o for o in others if o != big and box_area(o) < box_area(big) and box_inside_frac(o, big) >= rules.contain_frac]
    return any(box_iou(a, b) < rules.dup_iou for i, a in enumerate(inside) for b in inside[i + 1:])


def select_tool_boxes(
    boxes_xyxy: Sequence[Sequence[float]],
    size_wh: tuple[int, int],
    previous: dict[str, Box | None] | None = None,
    rules: BoxRules = BoxRules(),
) -> ToolBoxes:
    """Apply the module's rule to one frame's boxes; see the module docstring."""
    w, h = size_wh
    frame_area = float(w * h)
    result = ToolBoxes(boxes={"left": None, "right": None})
    boxes: list[Box] = []
    for raw in boxes_xyxy:
        x0, y0, x1, y1 = (float(v) for v in raw)
        b = (x0, y0, x1, y1)
        frac = box_area(b) / frame_area
        if frac < rules.min_area_frac:
            result.drop("too_small")
        elif frac > rules.max_area_frac:
            result.drop("too_large")
        else:
            boxes.append(b)
    merged = [b for b in boxes if _is_merge(b, boxes, rules)]
    result.drop("merged", len(merged))
    boxes = [b for b in boxes if b not in merged]
    # Tightest fit: smallest first, drop any later box covering an already kept one.
    kept: list[Box] = []
    for b in sorted(boxes, key=box_area):
        if any(box_iou(b, k) >= rules.dup_iou or box_inside_frac(k, b) >= rules.contain_frac for k in kept):
            result.drop("duplicate")
        else:
            kept.append(b)
    if len(kept) > 2:
        kept.sort(key=lambda b: (touches_border(b, size_wh, rules.border_px), box_area(b)), reverse=True)
        result.drop("extra", len(kept) - 2)
        kept = kept[:2]
    if len(kept) == 2:
        a, b = sorted(kept, key=lambda k: box_center(k)[0])
        result.boxes = {"left": a, "right": b}
        return result
    if len(kept) == 1:
        b = kept[0]
        spans = (b[2] - b[0]) > rules.merge_width_frac * w and b[0] <= rules.border_px and b[2] >= w - rules.border_px
        if spans:
            result.drop("merged")
            return result
        result.boxes[_side_for_single(b, size_wh, previous)] = b
    return result


def _side_for_single(b: Box, size_wh: tuple[int, int], previous: dict[str, Box | None] | None) -> str:
    cx, cy = box_center(b)
    prev = {t: p for t, p in (previous or {}).items() if p is not None}

    def dist(t: str) -> float:
        px, py = box_center(prev[t])
        return ((px - cx) ** 2 + (py - cy) ** 2) ** 0.5

    if len(prev) == 2:
        return min(prev, key=dist)
    if len(prev) == 1:
        (tool,) = prev
        if box_iou(b, prev[tool]) > 0 or dist(tool) < 0.25 * size_wh[0]:
            return tool
    return "left" if cx < size_wh[0] / 2 else "right"
