"""Optical-flow propagation: on real synthetic frames, on a known shift, and with frames a person kept."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.masks import mask_iou
from labeltool.refine import flow_propagate, left_view_at
from labeltool.refine.propagate import warp_mask, warp_point


def test_flow_propagation_beats_copying_the_mask(frames):
    rgbs, masks, tips = frames
    k, n = 8, 5
    out = flow_propagate(rgbs[k:k + n + 1], masks[k, 0], tuple(tips[k, 0]))
    assert len(out) == n
    flow_iou = [mask_iou(p.mask, masks[k + i, 0]) for i, p in enumerate(out, 1)]
    copy_iou = [mask_iou(masks[k, 0], masks[k + i, 0]) for i in range(1, n + 1)]
    flow_tip = [np.hypot(*(np.array(p.tip_xy) - tips[k + i, 0])) for i, p in enumerate(out, 1)]
    copy_tip = [np.hypot(*(tips[k, 0] - tips[k + i, 0])) for i in range(1, n + 1)]
    assert np.mean(flow_iou) > np.mean(copy_iou) + 0.05, (flow_iou, copy_iou)
    assert np.mean(flow_tip) < 0.5 * np.mean(copy_tip), (flow_tip, copy_tip)


def test_warp_with_a_known_shift_moves_mask_and_point():
    mask = np.zeros((60, 80), bool)
    mask[20:30, 10:20] = True
    flow_back = np.zeros((60, 80, 2), np.float32)
    flow_back[..., 0] = -5.0  # every pixel of the next frame came from 5 px to its left
    moved = warp_mask(mask, flow_back)
    assert moved[20:30, 15:25].all() and moved.sum() == mask.sum()
    assert warp_point((12.0, 22.0), flow_back) == pytest.approx((17.0, 22.0))
    assert warp_point((78.0, 22.0), flow_back) is None  # pushed out of the frame


def _shifted_frames(n: int, step_px: int = 3, size_hw: tuple[int, int] = (96, 128)) -> list[np.ndarray]:
    """A random texture moving ``step_px`` to the right per frame (what DIS tracks exactly)."""
    import cv2

    rng = np.random.default_rng(0)
    h, w = size_hw
    base = cv2.GaussianBlur(rng.integers(0, 256, (h, w + n * step_px, 3), dtype=np.uint8), (5, 5), 0)
    return [np.ascontiguousarray(base[:, n * step_px - i * step_px:n * step_px - i * step_px + w]) for i in range(n)]


def _square(x0: int, y0: int = 40, size: int = 16, size_hw: tuple[int, int] = (96, 128)) -> np.ndarray:
    m = np.zeros(size_hw, bool)
    m[y0:y0 + size, x0:x0 + size] = True
    return m


def _x0(mask: np.ndarray) -> float:
    return float(np.nonzero(mask)[1].min())


def test_the_mask_follows_a_known_motion():
    frames = _shifted_frames(5)
    out = flow_propagate(frames, _square(40), (48.0, 48.0))
    assert len(out) == 4 and not any(p.kept for p in out) and left_view_at(out, len(frames)) is None
    assert [round(_x0(p.mask)) for p in out] == [43, 46, 49, 52]  # 3 px a frame
    assert out[-1].tip_xy == pytest.approx((60.0, 48.0), abs=1.0)


def test_a_frame_a_person_labelled_is_kept_and_reseeds_the_flow():
    frames = _shifted_frames(5)
    person = _square(70)  # frame 2: a person put the tool elsewhere
    out = flow_propagate(frames, _square(40), None, keep={2: (person, (75.0, 45.0))})
    assert [p.kept for p in out] == [False, True, False, False]
    assert np.array_equal(out[1].mask, person) and out[1].tip_xy == (75.0, 45.0)
    assert [round(_x0(p.mask)) for p in out[2:]] == [73, 76]  # carried on from the person's mask
    assert out[3].tip_xy == pytest.approx((81.0, 45.0), abs=1.0)


def test_a_kept_absent_label_stops_the_run_and_leaving_the_view_is_reported():
    frames = _shifted_frames(5)
    out = flow_propagate(frames, _square(40), None, keep={2: (np.zeros((96, 128), bool), None)})
    assert [p.kept for p in out] == [False, True] and left_view_at(out, len(frames)) is None
    leaving = flow_propagate(_shifted_frames(8, step_px=6), _square(110, size=12), None)
    at = left_view_at(leaving, 8)
    assert at is not None and len(leaving) == at - 1 and 1 < at < 8  # the mask slid off the right edge
    assert all(int(p.mask.sum()) >= 16 for p in leaving)
