"""Soft (coverage) targets and the tip heatmap head of the learned proposer."""

from __future__ import annotations

import numpy as np
import torch

from labeltool.learn.augment import AugmentConfig, geometric
from labeltool.learn.checkpoint import checkpoint_bytes, load_segmenter
from labeltool.learn.features import coverage, label_map, soft_targets
from labeltool.learn.net import N_CLASSES, NetConfig, ToolNet
from labeltool.learn.tips import decode_tip, tip_heatmaps, tip_loss, tip_targets
from labeltool.learn.train import TrainConfig, TrainFrame, _batch, train_net


def test_coverage_keeps_the_sub_pixel_outline_that_the_class_map_rounds_away():
    mask = np.zeros((48, 64), bool)
    mask[:, :11] = True  # 11 stored columns: 5.5 work columns at half the size
    cover = coverage({"left": mask, "right": None}, (32, 24))
    assert cover.shape == (24, 32, 2) and cover.dtype == np.float32
    assert np.allclose(cover[:, 5, 0], 0.5) and np.allclose(cover[:, :5, 0], 1.0) and not cover[..., 1].any()
    assert (label_map({"left": mask}, (32, 24), cover)[:, 5] == 1).all()  # the class map rounds the half up
    target = soft_targets(cover)
    assert target.shape == (3, 24, 32) and np.allclose(target.sum(0), 1.0)
    assert np.allclose(target[0, :, 5], 0.5) and np.allclose(target[1, :, 5], 0.5)


def test_soft_targets_share_a_pixel_claimed_by_both_tools():
    cover = np.zeros((2, 2, 2), np.float32)
    cover[0, 0] = (0.9, 0.6)  # both masks claim the pixel (overlapping labels): scaled to fill it
    t = soft_targets(cover)
    assert np.allclose(t[:, 0, 0], (0.0, 0.6, 0.4)) and np.allclose(t[:, 1, 1], (1.0, 0.0, 0.0))


def test_the_tip_heatmap_peaks_at_the_tip_and_a_flip_swaps_the_tools():
    maps = tip_heatmaps([(10.0, 5.0), None], (32, 24))
    assert maps.shape == (24, 32, 2) and maps[5, 10, 0] == 1.0 and not maps[..., 1].any()
    rng = np.random.default_rng(0)
    labels = np.zeros((24, 32), np.uint8)
    flip = AugmentConfig(flip=1.0, rotate_deg=0.0, scale=(1.0, 1.0), shift_frac=0.0)
    s = geometric(rng, np.zeros((24, 32, 3), np.uint8), None, labels, (32, 24), flip, tipmap=maps)
    assert s.tipmap[..., 0].max() == 0.0, "the left tool's tip, flipped, is the right tool's"
    assert np.unravel_index(np.argmax(s.tipmap[..., 1]), (24, 32)) == (5, 31 - 10)


def test_tip_targets_drop_a_tip_outside_the_crop_and_the_loss_prefers_the_right_peak():
    maps = np.stack([tip_heatmaps([(10.0, 5.0), None], (32, 24)), tip_heatmaps([None, (31.9, 23.9)], (32, 24))])
    maps[1, ..., 1] *= 0.3  # the peak fell outside the crop: only its tail is left
    target, valid = tip_targets(maps)
    assert valid.tolist() == [[True, False], [False, False]]
    assert np.isclose(target[0, 0].sum(), 1.0) and target[1].sum() == 0
    good = torch.full((2, 2, 24, 32), -5.0)
    good[0, 0, 5, 10] = 5.0
    bad = torch.full((2, 2, 24, 32), -5.0)
    bad[0, 0, 20, 25] = 5.0
    t, v = torch.from_numpy(target), torch.from_numpy(valid.astype(np.float32))
    assert float(tip_loss(good, t, v)) < float(tip_loss(bad, t, v))
    assert float(tip_loss(bad, t * 0, v * 0)) == 0.0


def test_decode_tip_is_sub_pixel_and_stays_on_its_own_tool():
    logits = np.full((24, 32), -10.0, np.float32)
    logits[5, 10], logits[5, 11] = 4.0, 4.0            # a peak between two pixels
    logits[20, 28] = 9.0                               # the other tool's stronger peak
    mask = np.zeros((24, 32), bool)
    mask[3:8, 2:10] = True
    x, y = decode_tip(logits, mask)
    assert abs(x - 10.5) < 1e-3 and abs(y - 5.0) < 1e-3
    assert decode_tip(logits, np.zeros_like(mask)) is None


def _frames(n=4, w=128, h=96):
    rng = np.random.default_rng(3)
    out = []
    for i in range(n):
        rgb = rng.integers(20, 60, (h, w, 3), dtype=np.uint8)
        left = np.zeros((h, w), bool)
        y = 20 + 8 * i
        left[y:y + 10, :60] = True
        rgb[left] = 220
        tip = (57.0, y + 4.5)  # the residents' convention: a little behind the mask's front
        cover = coverage({"left": left, "right": None}, (w, h))
        out.append(TrainFrame(rgb=rgb, labels=label_map({"left": left}, (w, h), cover), background=None,
                              cover=cover, tipmap=tip_heatmaps([tip, None], (w, h))))
    return out


def test_a_batch_carries_soft_targets_and_tip_targets():
    cfg = TrainConfig(batch_size=3, crop_wh=(128, 96), work_wh=(128, 96))
    x, y, weight, tip = _batch(np.random.default_rng(0), _frames(), cfg, AugmentConfig(flip=0.0, rotate_deg=0.0))
    assert y.dtype == torch.float32 and tuple(y.shape) == (3, 3, 96, 128)
    assert torch.allclose(y.sum(1), torch.ones(3, 96, 128), atol=1e-5)
    target, valid = tip
    assert tuple(target.shape) == (3, 2, 96 * 128) and valid[:, 1].sum() == 0
    hard = TrainConfig(batch_size=3, crop_wh=(128, 96), work_wh=(128, 96), soft_labels=False, tip_head=False)
    _, y2, _, tip2 = _batch(np.random.default_rng(0), _frames(), hard, AugmentConfig())
    assert y2.dtype == torch.int64 and tip2 is None


def test_a_trained_tip_head_finds_the_tip_and_survives_the_checkpoint():
    frames = _frames()
    cfg = TrainConfig(steps=120, batch_size=4, crop_wh=(128, 96), work_wh=(128, 96), widths=(8, 16, 16, 16),
                      full_res=4, lr=1e-2, seed=0)
    still = AugmentConfig(flip=0.0, rotate_deg=0.0, scale=(1.0, 1.0), shift_frac=0.0, jpeg_p=0.0, noise_p=0.0,
                          blur_p=0.0)
    net, _ = train_net(frames, cfg, augment_cfg=still)
    assert net.config.tips == 2
    seg = load_segmenter(checkpoint_bytes(net, work_wh=(128, 96), background=False, size_wh=(128, 96)))
    f = frames[1]
    pred = seg.predict(f.rgb)
    assert pred["left"].mask is not None and pred["left"].tip_xy is not None
    assert np.hypot(pred["left"].tip_xy[0] - 57.0, pred["left"].tip_xy[1] - 32.5) < 1.5
    old = ToolNet(NetConfig(in_channels=5, widths=(8, 16, 16, 16), full_res=4))  # no tip head
    assert old(torch.zeros(1, 5, 96, 128)).shape[1] == N_CLASSES
    seg_old = load_segmenter(checkpoint_bytes(old.eval(), work_wh=(128, 96), background=False, size_wh=(128, 96)))
    assert seg_old.outputs(f.rgb)[1] is None


def test_a_focused_crop_keeps_its_point_inside_and_outline_points_lie_on_a_tool_edge():
    from labeltool.learn.augment import warp_matrix
    from labeltool.learn.train import _outline_point

    cfg = AugmentConfig()
    rng = np.random.default_rng(7)
    kept = 0
    for _ in range(200):
        focus = (float(rng.uniform(0, 320)), float(rng.uniform(0, 240)))
        m, _flipped, (x0, y0) = warp_matrix(rng, (320, 240), (160, 120), cfg, focus)
        x, y = m @ np.array([focus[0], focus[1], 1.0])     # in the crop
        if 0 <= x + x0 < 320 and 0 <= y + y0 < 240:         # the warp kept the point in the frame
            kept += 1
            assert -1.0 < x < 161.0 and -1.0 < y < 121.0, (focus, x, y)
    assert kept > 150
    labels = np.zeros((24, 32), np.uint8)
    labels[5:15, 4:20] = 2
    for _ in range(20):
        px, py = _outline_point(rng, labels)
        y, x = int(py), int(px)
        assert labels[y, x] == 2 and (labels[y - 1:y + 2, x - 1:x + 2] == 0).any()
    assert _outline_point(rng, np.zeros((24, 32), np.uint8)) is None


def test_decode_tip_stays_near_the_mask_rule_tip():
    logits = np.full((24, 32), -10.0, np.float32)
    logits[5, 10] = 4.0   # the peak near the rule's tip
    logits[6, 25] = 9.0   # a stronger peak on the same mask, far from the tool's distal end
    mask = np.zeros((24, 32), bool)
    mask[4:8, 2:28] = True
    assert decode_tip(logits, mask)[0] > 20, "without the rule's tip, the strongest peak on the mask wins"
    x, y = decode_tip(logits, mask, around_xy=(11.0, 5.0), search_px=4)
    assert abs(x - 10.0) < 0.1 and abs(y - 5.0) < 0.1
    assert decode_tip(logits, mask, around_xy=(11.0, 20.0), search_px=2) == (11.0, 20.0)  # nothing near: the rule
