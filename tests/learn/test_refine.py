"""Full-resolution refinement of the learned segmenter: flip averaging, guided upsampling, tips."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from labeltool.learn.net import NetConfig, ToolNet
from labeltool.learn.predict import Segmenter
from labeltool.learn.refine import flip_average, guided_filter, guided_upsample, luminance


def _shaft_frame(h=96, w=128, tip_xy=(90.0, 60.0), radius_px=5.0, bench=40, metal=15, noise=2.0, seed=0):
    """A dark shaft (grey ``metal``) entering from the top-left corner onto a dark bench, with
    sensor noise and JPEG compression, as in real bench-top video; returns (rgb, mask)."""
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    a, b = np.array([0.0, 0.0]), np.array(tip_xy)
    d = b - a
    t = np.clip(((xs - a[0]) * d[0] + (ys - a[1]) * d[1]) / (d @ d), 0, 1)
    dist = np.hypot(xs - a[0] - t * d[0], ys - a[1] - t * d[1])
    mask = dist < radius_px
    img = np.where(mask, metal, bench).astype(np.float64)
    img += np.random.default_rng(seed).normal(0, noise, img.shape)
    rgb = np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2)
    ok, jpg = cv2.imencode(".jpg", rgb, [cv2.IMWRITE_JPEG_QUALITY, 90])
    return cv2.imdecode(jpg, cv2.IMREAD_UNCHANGED), mask


def _iou(a, b):
    return np.count_nonzero(a & b) / np.count_nonzero(a | b)


def test_flip_average_of_a_mirrored_view_swaps_left_and_right():
    rng = np.random.default_rng(0)
    prob = rng.random((3, 6, 8)).astype(np.float32)
    prob /= prob.sum(0)
    mirrored = prob[[0, 2, 1], :, ::-1]  # what a flip-consistent network says about the flipped frame
    assert np.allclose(flip_average(prob, mirrored), prob)
    other = rng.random((3, 6, 8)).astype(np.float32)
    out = flip_average(prob, other)
    assert np.allclose(out[1], 0.5 * (prob[1] + other[2, :, ::-1]))  # left from the flipped view's right


def test_guided_filter_keeps_constants_and_sums():
    guide = np.random.default_rng(1).random((40, 50)).astype(np.float32)
    p = np.random.default_rng(2).random((3, 40, 50)).astype(np.float32)
    p /= p.sum(0)
    q = guided_filter(guide, p)
    assert np.allclose(q.sum(0), 1.0, atol=1e-4), "linear in the maps: probabilities still sum to one"
    ones = guided_filter(guide, np.ones((1, 40, 50), np.float32))
    assert np.allclose(ones, 1.0, atol=1e-5)
    with pytest.raises(ValueError, match="resize them to one size"):
        guided_filter(guide, np.ones((1, 20, 25), np.float32))


def test_guided_upsampling_puts_a_coarse_outline_on_the_image_edge():
    """Probabilities from a half-size, blurred and shifted view: bilinear upsampling leaves the
    outline where they cross (1 px off here), the guided filter moves it onto the shaft's edge."""
    rgb, truth = _shaft_frame()
    h, w = truth.shape
    off = np.roll(truth, 1, axis=1).astype(np.float32)  # the network's outline, a pixel off
    coarse = cv2.resize(cv2.GaussianBlur(off, (0, 0), 1.5), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    prob = np.stack([1.0 - coarse, coarse, np.zeros_like(coarse)]).astype(np.float32)
    bilinear = guided_upsample(prob, rgb, radius_px=0)
    guided = guided_upsample(prob, rgb)
    iou_bilinear = _iou(bilinear[1] > bilinear[0], truth)
    iou_guided = _iou(guided[1] > guided[0], truth)
    assert iou_guided > iou_bilinear + 0.03, (iou_bilinear, iou_guided)
    assert iou_guided > 0.9


def test_guided_upsampling_in_a_flat_region_only_smooths():
    rgb = np.full((48, 64, 3), 30, np.uint8)  # no edge to follow
    coarse = np.zeros((24, 32), np.float32)
    coarse[8:16, 8:24] = 1.0
    prob = np.stack([1.0 - coarse, coarse, np.zeros_like(coarse)])
    bilinear = guided_upsample(prob, rgb, radius_px=0)
    guided = guided_upsample(prob, rgb)
    assert abs(np.count_nonzero(guided[1] > 0.5) - np.count_nonzero(bilinear[1] > 0.5)) <= 0.1 * np.count_nonzero(
        bilinear[1] > 0.5)


def test_luminance_is_in_unit_range():
    lum = luminance(np.array([[[0, 0, 0], [255, 255, 255]]], np.uint8))
    assert lum.dtype == np.float32 and lum.min() == 0.0 and lum.max() == 1.0


def test_segmenter_gives_masks_and_tips_at_the_stored_size():
    net = ToolNet(NetConfig(in_channels=5, widths=(4, 8, 8, 8), full_res=2))
    seg = Segmenter(net, work_wh=(64, 48), background=False)
    rgb, _ = _shaft_frame()
    pred = seg.predict(rgb)
    assert set(pred) == {"left", "right"}
    for p in pred.values():
        assert p.mask is None or p.mask.shape == rgb.shape[:2]


def test_flip_averaging_makes_a_random_network_mirror_consistent():
    """With flip averaging, the left tool of a frame is exactly the right tool of its mirror image
    (both views are the same two network passes, in the other order)."""
    import torch

    torch.manual_seed(0)
    net = ToolNet(NetConfig(in_channels=5, widths=(4, 8, 8, 8), full_res=2)).eval()
    rgb = np.random.default_rng(3).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    mirror = np.ascontiguousarray(rgb[:, ::-1])
    seg = Segmenter(net, work_wh=(64, 48), background=False, flip=True)
    p, pm = seg.probabilities(rgb), seg.probabilities(mirror)
    assert np.allclose(pm, p[[0, 2, 1], :, ::-1], atol=1e-5)
    plain = Segmenter(net, work_wh=(64, 48), background=False, flip=False)
    assert not np.allclose(plain.probabilities(mirror), plain.probabilities(rgb)[[0, 2, 1], :, ::-1], atol=1e-3)


def _drawn_shaft(angle_deg: float, tool: str, length_px: float = 200.0, radius_px: float = 6.0, size_wh=(640, 480)):
    """A shaft drawn from the tool's top corner at ``angle_deg`` with a round end; its tip (the
    residents' convention here) is the centre of that end, a radius inside the mask's front.
    Returns (mask, tip)."""
    w, h = size_wh
    start = np.array([0.0, 0.0]) if tool == "left" else np.array([w - 1.0, 0.0])
    sign = 1.0 if tool == "left" else -1.0
    a = np.deg2rad(angle_deg)
    direction = np.array([sign * np.cos(a), np.sin(a)])
    end = start + length_px * direction
    mask = np.zeros((h, w), np.uint8)
    cv2.line(mask, tuple(int(round(v)) for v in start), tuple(int(round(v)) for v in end), 1,
             thickness=int(2 * radius_px), lineType=cv2.LINE_8)
    return mask.astype(bool), (float(end[0]), float(end[1]))


def test_the_learned_tip_offset_finds_a_known_tip_on_drawn_shafts():
    """Curated shafts whose tip lies a fixed distance inside the mask's front: the offset learned
    from three of them puts the tip of others (other angles, both hands) within a pixel."""
    from labeltool.learn.refine import apply_tip_offset, learn_tip_offset, tip_offset_of
    from labeltool.propose.tips import mask_to_tip_xy

    curated = [_drawn_shaft(angle, tool) for angle, tool in ((30, "left"), (45, "right"), (55, "left"))]
    offsets = [tip_offset_of(m, tool, mask_to_tip_xy(m, tool), tip)
               for (m, tip), tool in zip(curated, ("left", "right", "left"))]
    along, across = learn_tip_offset(offsets)
    assert along < -1.0 and abs(across) < 1.0, (along, across)  # the tip lies behind the front, on the axis
    for angle, tool in ((20, "right"), (40, "left"), (60, "right")):
        mask, tip = _drawn_shaft(angle, tool)
        rule = mask_to_tip_xy(mask, tool)
        moved = apply_tip_offset(mask, tool, rule, (along, across))
        before = np.hypot(rule[0] - tip[0], rule[1] - tip[1])
        after = np.hypot(moved[0] - tip[0], moved[1] - tip[1])
        assert after < 1.0 and after < before, (angle, tool, before, after)


def test_tip_offset_needs_a_few_curated_tips():
    from labeltool.learn.refine import MIN_TIP_SAMPLES, apply_tip_offset, learn_tip_offset

    assert learn_tip_offset([(-2.0, 0.0)] * (MIN_TIP_SAMPLES - 1)) == (0.0, 0.0)
    mask, tip = _drawn_shaft(30, "left")
    assert apply_tip_offset(mask, "left", tip, (0.0, 0.0)) == tip
