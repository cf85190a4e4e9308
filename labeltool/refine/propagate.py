"""Carry a corrected mask (and its tip) forward to the next frames, with a confidence per frame.

Weight-free route (:func:`track_flow`): dense optical flow (OpenCV DIS) between consecutive
frames. For each step the *backward* flow (next → previous) is computed, so every pixel of the
next frame looks up where it came from and the mask is warped by a remap with nearest sampling
(no holes, no smearing). The tip moves with the flow too: the backward flow is inverted at the
tip by a short fixed-point iteration. Frames a person already labelled are *kept*: they are not
warped, and the flow carries on from the person's mask (re-seeding; a person's mask beats a
warped one).

**Confidence** of a propagated frame: each step is checked two ways, and the lower counts.
*Forward-backward* (:func:`round_trip_iou`): the *forward* flow (previous → next) is computed too,
the warped mask is warped back with it, and the IoU of that round trip with the mask it started
from is taken (consistency at the level of the mask: pixel-wise flow errors are large on a
textureless shaft even when the mask moves right, while a mask that jumped does not come back).
*Photometric* (:func:`brightness_agreement`): the share of the warped mask's pixels whose
brightness the backward flow explains within :data:`BRIGHTNESS_TOLERANCE` grey levels (a scene
cut, smoke or a tool leaving its texture break it, even where both flows agree on "no motion").
On the synthetic videos good steps score 0.96-1.0; steps where the mask lost its tool (frames
skipped, a scene cut) 0.16-0.46. A frame's confidence is the lowest step confidence since the
seed or the last frame a person labelled (a warped mask is no surer than its weakest step).
The run **stops early** at the first frame whose confidence falls below the threshold (default
:data:`MIN_CONFIDENCE`), without keeping it, instead of drifting on; it also stops when the mask
leaves the view, after a person's "absent", or when asked to (``should_stop``, the page's Cancel).

With SAM 2 configured, :func:`track_sam2` runs its video predictor prompted with the masks
themselves (mask prompts, not sampled points), both tools as separate object ids, re-prompted with
a person's masks where it passes a frame they labelled; its confidence is the lower of SAM 2's
presence score and the agreement (IoU) of its mask with the flow-warped previous mask, and two
tools' masks merging (one object taking the other's place) stop the run.

Conventions: frames ``(H, W, 3)`` uint8 RGB, masks ``(H, W)`` bool, tips ``(x, y)`` pixels.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MIN_AREA_PX = 16  # a warped mask smaller than this means the tool has left the view
MIN_CONFIDENCE = 0.7   # propagation stops before a frame whose confidence is below this
BRIGHTNESS_TOLERANCE = 20  # grey levels within which the warp explains a pixel
MERGED_IOU = 0.5       # SAM 2: the two tools' masks overlapping this much have merged (an identity swap)
LEFT_VIEW, LOW_CONFIDENCE, CANCELLED, MERGED = "left the view", "low confidence", "cancelled", "tools merged"
TOOL_OBJECT_IDS = {"left": 1, "right": 2}  # SAM 2 object ids: the two tools are tracked apart


TipXY = tuple[float, float]


@dataclass(frozen=True)
class Propagated:
    """One frame after the seed: the warped mask and tip (``None`` when it left the frame), or,
    with ``kept``, the label a person already made there (returned as it is, not warped)."""

    mask: np.ndarray
    tip_xy: TipXY | None
    kept: bool = False
    confidence: float | None = None  # in [0, 1]; None for a kept frame


@dataclass
class Track:
    """A propagation's frames (one :class:`Propagated` per frame reached after the seed) and why it
    ended early: ``stop`` is :data:`LEFT_VIEW`, :data:`LOW_CONFIDENCE`, :data:`CANCELLED`,
    :data:`MERGED` or ``None`` (it reached the last frame, or a person's "absent");
    ``stop_index`` is the position, in the frames given, of the first frame it did not keep."""

    steps: list[Propagated] = field(default_factory=list)
    stop: str | None = None
    stop_index: int | None = None
    stop_confidence: float | None = None

    def end(self, reason: str, index: int, confidence: float | None = None) -> Track:
        self.stop, self.stop_index, self.stop_confidence = reason, index, confidence
        return self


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


def brightness_agreement(prev_gray: np.ndarray, next_gray: np.ndarray, flow_back: np.ndarray,
                         mask_next: np.ndarray, tolerance: int = BRIGHTNESS_TOLERANCE) -> float:
    """Share of ``mask_next``'s pixels whose grey level the backward flow explains: ``next(p)`` within
    ``tolerance`` of ``prev(p + flow_back(p))`` (1.0 for an empty mask)."""
    import cv2

    ys, xs = np.nonzero(mask_next)
    if xs.size == 0:
        return 1.0
    back = flow_back[ys, xs]
    px = (xs + back[:, 0]).astype(np.float32).reshape(-1, 1)
    py = (ys + back[:, 1]).astype(np.float32).reshape(-1, 1)
    came_from = cv2.remap(prev_gray, px, py, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1)
    return float(np.mean(np.abs(came_from.astype(np.int16) - next_gray[ys, xs].astype(np.int16)) <= tolerance))


def round_trip_iou(mask_prev: np.ndarray, mask_next: np.ndarray, flow_fwd: np.ndarray) -> float:
    """IoU of ``mask_prev`` with ``mask_next`` warped back by the forward flow (previous → next):
    the step's forward-backward consistency (1.0 when both are empty)."""
    from labeltool.masks import mask_iou

    return float(mask_iou(mask_prev, warp_mask(mask_next, flow_fwd)))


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


def track_flow(
    frames_rgb: Sequence[np.ndarray], mask: np.ndarray, tip_xy: TipXY | None = None,
    *, keep: Mapping[int, tuple[np.ndarray, TipXY | None]] | None = None,
    min_confidence: float | None = MIN_CONFIDENCE, should_stop: Callable[[], bool] | None = None,
) -> Track:
    """Propagate ``mask`` (on ``frames_rgb[0]``) through ``frames_rgb[1:]`` with a confidence per frame.

    ``keep[i]`` (``i >= 1``) is ``(mask, tip_xy)`` of a label a person already made on frame ``i``:
    that frame comes back as it is (``kept=True``) and the flow re-seeds from it. The run ends
    early as the module docstring says (``min_confidence=None``: never for low confidence).
    """
    import cv2

    frames = list(frames_rgb)
    track = Track()
    if not frames:
        return track
    if mask.shape != frames[0].shape[:2]:
        raise ValueError(f"mask is {mask.shape} but the frames are {frames[0].shape[:2]}")
    keep = keep or {}
    cur, tip, chain = mask.astype(bool), tip_xy, 1.0
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    for i in range(1, len(frames)):
        if should_stop is not None and should_stop():
            return track.end(CANCELLED, i)
        if i in keep:
            cur, tip, chain = np.asarray(keep[i][0], dtype=bool), keep[i][1], 1.0
            track.steps.append(Propagated(mask=cur, tip_xy=tip, kept=True))
            if not cur.any():  # the person said the tool is not there: nothing left to carry on
                return track
            continue
        prev_gray, next_gray = _gray(frames[i - 1]), _gray(frames[i])
        if frames[i - 1].shape != frames[i].shape:
            raise ValueError(f"frames differ in size: {frames[i - 1].shape} vs {frames[i].shape}")
        back = dis.calc(next_gray, prev_gray, None)
        warped = warp_mask(cur, back)
        if int(warped.sum()) < MIN_AREA_PX:
            return track.end(LEFT_VIEW, i)
        step = min(round_trip_iou(cur, warped, dis.calc(prev_gray, next_gray, None)),
                   brightness_agreement(prev_gray, next_gray, back, warped))
        chain = min(chain, step)
        if min_confidence is not None and chain < min_confidence:
            return track.end(LOW_CONFIDENCE, i, chain)
        cur = warped
        tip = warp_point(tip, back) if tip is not None else None
        track.steps.append(Propagated(mask=cur, tip_xy=tip, confidence=round(chain, 4)))
    return track


def flow_propagate(
    frames_rgb: Sequence[np.ndarray], mask: np.ndarray, tip_xy: TipXY | None = None,
    *, keep: Mapping[int, tuple[np.ndarray, TipXY | None]] | None = None,
    min_confidence: float | None = None,
) -> list[Propagated]:
    """The frames of :func:`track_flow` (by default without the low-confidence stop): one result per
    frame reached, stopping when the warped mask vanishes (see :func:`left_view_at`) or after a
    kept empty mask (the person marked the tool absent)."""
    return track_flow(frames_rgb, mask, tip_xy, keep=keep, min_confidence=min_confidence).steps


def left_view_at(results: Sequence[Propagated], n_frames: int) -> int | None:
    """Position (in the frames given) where the mask left the view, or ``None`` when the
    propagation reached the last frame or stopped at a person's "absent"."""
    if len(results) >= n_frames - 1:
        return None
    if results and results[-1].kept and not results[-1].mask.any():
        return None
    return len(results) + 1


def track_sam2(
    tracker: Any, frames_rgb: Sequence[np.ndarray], masks: Mapping[str, np.ndarray | None], tool: str,
    tip_xy: TipXY | None = None, *, keep: Mapping[int, Mapping[str, tuple[np.ndarray, TipXY | None]]] | None = None,
    min_confidence: float | None = MIN_CONFIDENCE, should_stop: Callable[[], bool] | None = None,
) -> Track:
    """Propagate ``tool`` with SAM 2's video predictor (:class:`~labeltool.propose.sam2_backend.Sam2VideoTracker`).

    ``masks`` holds both tools' masks on ``frames_rgb[0]``: each non-empty one is a mask prompt for
    its own object id (:data:`TOOL_OBJECT_IDS`), so the two instruments are tracked apart.
    ``keep[i]`` holds the labels a person made on frame ``i`` by tool: the frame comes back as it is
    for ``tool``, and every such mask re-prompts its object there (a correction carries forward).
    The tip follows the optical flow. Ends early as the module docstring says.
    """
    import cv2

    frames = list(frames_rgb)
    track = Track()
    seed = {TOOL_OBJECT_IDS[t]: np.asarray(m, bool) for t, m in masks.items() if m is not None and np.any(m)}
    obj, others = TOOL_OBJECT_IDS[tool], [TOOL_OBJECT_IDS[t] for t in masks if t != tool]
    if len(frames) < 2 or obj not in seed:
        return track
    keep = keep or {}
    tracker.start(frames[0], masks=seed)
    prev, tip, chain = seed[obj], tip_xy, 1.0
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    for i in range(1, len(frames)):
        if should_stop is not None and should_stop():
            return track.end(CANCELLED, i)
        person = {t: v for t, v in (keep.get(i) or {}).items() if v[0] is not None}
        prompts = {TOOL_OBJECT_IDS[t]: np.asarray(m, bool) for t, (m, _tip) in person.items() if np.any(m)}
        out = tracker.track(frames[i], masks=prompts or None)
        back = dis.calc(_gray(frames[i]), _gray(frames[i - 1]), None)
        if tool in person:
            prev, tip, chain = np.asarray(person[tool][0], bool), person[tool][1], 1.0
            track.steps.append(Propagated(mask=prev, tip_xy=tip, kept=True))
            if not prev.any():
                return track
            continue
        mask, presence = out.get(obj, (np.zeros_like(prev), 0.0))
        mask = np.asarray(mask, bool)
        if int(mask.sum()) < MIN_AREA_PX:
            return track.end(LEFT_VIEW, i)
        if any(_iou(mask, np.asarray(out[o][0], bool)) >= MERGED_IOU for o in others if o in out):
            return track.end(MERGED, i, 0.0)
        agreement = _iou(mask, warp_mask(prev, back))
        chain = min(chain, float(presence), agreement)
        if min_confidence is not None and chain < min_confidence:
            return track.end(LOW_CONFIDENCE, i, chain)
        tip = warp_point(tip, back) if tip is not None else None
        prev = mask
        track.steps.append(Propagated(mask=mask, tip_xy=tip, confidence=round(chain, 4)))
    return track


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    from labeltool.masks import mask_iou

    return float(mask_iou(a, b))


def sam2_propagate(
    segmenter: Any, frames_rgb: Sequence[np.ndarray], mask: np.ndarray, tip_xy: tuple[float, float] | None = None
) -> list[Propagated]:
    """One mask through SAM 2's video predictor (:func:`track_sam2` with one object and no
    low-confidence stop); the tip follows the optical flow."""
    return track_sam2(segmenter.tracker(), frames_rgb, {"left": mask}, "left", tip_xy, min_confidence=None).steps
