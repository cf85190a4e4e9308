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


def test_a_known_motion_is_confident_and_a_scene_cut_stops_the_run_before_it():
    from labeltool.refine.propagate import LOW_CONFIDENCE, MIN_CONFIDENCE, track_flow

    frames = _shifted_frames(7)
    cut = np.random.default_rng(9).integers(0, 256, frames[0].shape, dtype=np.uint8)  # another scene
    frames[4] = cut
    track = track_flow(frames, _square(40), (48.0, 48.0))
    assert [round(_x0(p.mask)) for p in track.steps] == [43, 46, 49]  # frames 1-3 reached...
    assert all(p.confidence > 0.95 for p in track.steps), [p.confidence for p in track.steps]
    assert track.stop == LOW_CONFIDENCE and track.stop_index == 4  # ...and the cut is not kept
    assert track.stop_confidence < MIN_CONFIDENCE
    drifting = track_flow(frames, _square(40), None, min_confidence=None)  # without the stop it drifts on
    assert len(drifting.steps) == 6 and drifting.steps[3].confidence < MIN_CONFIDENCE
    assert all(p.confidence <= drifting.steps[3].confidence for p in drifting.steps[3:])  # the weakest step


def test_a_run_is_cancelled_between_frames_and_a_person_resets_the_confidence():
    from labeltool.refine.propagate import CANCELLED, track_flow

    frames = _shifted_frames(6)
    asked = iter([False, False, True])
    track = track_flow(frames, _square(40), None, should_stop=lambda: next(asked))
    assert len(track.steps) == 2 and track.stop == CANCELLED and track.stop_index == 3
    kept = track_flow(frames, _square(40), None, keep={2: (_square(70), None)})
    assert kept.steps[1].kept and kept.steps[1].confidence is None and kept.steps[2].confidence > 0.95


def test_sam2_is_prompted_with_both_masks_as_separate_objects_and_re_prompted_by_a_person(tiny_sam2_video):
    """The mask-prompt path with a tiny random SAM 2 (its masks mean nothing; its API does): each tool
    is its own object id, a person's mask re-prompts its object, and when the random weights make the
    two objects one blob the run stops instead of carrying a swapped identity on."""
    from labeltool.refine.propagate import MERGED, TOOL_OBJECT_IDS, track_sam2

    tracker = tiny_sam2_video.tracker()
    frames = _shifted_frames(4)
    left, right = _square(20, y0=20, size=20), _square(80, y0=50, size=24)
    first = tracker.start(frames[0], masks={1: left, 2: right})
    assert set(first) == {1, 2}
    assert mask_iou(first[1][0], left) > 0.8 and mask_iou(first[2][0], right) > 0.8  # mask prompts, kept apart
    person = _square(60, y0=10, size=20)
    again = tracker.track(frames[1], masks={TOOL_OBJECT_IDS["right"]: person})  # a person's correction
    assert set(again) == {1, 2} and mask_iou(again[2][0], person) > 0.8
    with pytest.raises(ValueError, match="not seeded"):
        tracker.track(frames[2], masks={7: person})
    track = track_sam2(tracker, frames, {"left": left, "right": right}, "left", (25.0, 25.0),
                       keep={1: {"left": (left, (25.0, 25.0)), "right": (right, None)}})
    assert track.steps[0].kept and track.steps[0].tip_xy == (25.0, 25.0)
    # random weights: after the re-prompt both objects come out as the same blob
    assert track.stop == MERGED and track.stop_index == 2, (track.stop, track.stop_index)
