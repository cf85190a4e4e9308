"""Pure parts of the learned proposer: labels at the work size, augmentation, split, checkpoint."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.learn.augment import AugmentConfig, augment, geometric
from labeltool.learn.checkpoint import checkpoint_bytes, load_segmenter
from labeltool.learn.features import (
    background_indices,
    input_array,
    label_map,
    loss_weights,
    median_background,
)
from labeltool.learn.net import NetConfig, ToolNet, fused_for_inference
from labeltool.learn.predict import class_masks, clean_mask
from labeltool.learn.validation import holdout_split, score_predictions
from labeltool.record import LabelRecord, LabelStatus
from labeltool.store.models_registry import ModelError


def _two_tools(h=48, w=64):
    left = np.zeros((h, w), bool)
    left[:, :10] = True
    right = np.zeros((h, w), bool)
    right[:20, -12:] = True
    return left, right


def test_label_map_halves_the_size_and_keeps_each_tool():
    left, right = _two_tools()
    labels = label_map({"left": left, "right": right}, (32, 24))
    assert labels.shape == (24, 32)
    assert (labels[:, :5] == 1).all() and (labels[:10, -6:] == 2).all()
    assert (labels[20:, 10:20] == 0).all()
    assert label_map({"left": None, "right": None}, (32, 24)).max() == 0


def test_a_flip_swaps_left_and_right_labels():
    rng = np.random.default_rng(0)
    left, right = _two_tools()
    labels = label_map({"left": left, "right": right}, (64, 48))
    rgb = np.zeros((48, 64, 3), np.uint8)
    no_warp = AugmentConfig(flip=1.0, rotate_deg=0.0, scale=(1.0, 1.0), shift_frac=0.0)
    sample = geometric(rng, rgb, None, labels, (64, 48), no_warp)
    flipped = sample.labels
    assert sample.offset_xy == (0, 0) and sample.weight is None
    assert (flipped[:, -5:] == 2).all(), "the left tool, now on the right, is the right tool"
    assert (flipped[:10, :6] == 1).all()


def test_augment_is_deterministic_for_a_seed_and_keeps_shapes():
    rgb = np.random.default_rng(1).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    labels = label_map(dict(zip(("left", "right"), _two_tools())), (64, 48))
    bg = np.zeros((48, 64), np.float32)
    weight = np.ones((48, 64), np.float32)
    a = augment(np.random.default_rng(5), rgb, bg, labels, (40, 30), weight=weight)
    b = augment(np.random.default_rng(5), rgb, bg, labels, (40, 30), weight=weight)
    assert a.rgb.shape == (30, 40, 3) and a.background.shape == (30, 40) and a.labels.shape == (30, 40)
    assert a.weight.shape == (30, 40) and np.allclose(a.weight, 1.0), "weights warp with the labels"
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.labels, b.labels) and a.offset_xy == b.offset_xy
    assert set(np.unique(a.labels)) <= {0, 1, 2}


def test_input_channels_and_background():
    frames = [np.full((6, 8, 3), v, np.uint8) for v in (10, 200, 12, 11)]
    assert median_background(frames).max() in (11, 12)
    x = input_array(frames[0], np.zeros((6, 8), np.float32))
    assert x.shape == (6, 6, 8) and x[3, 0, 0] < 0 < x[3, 0, -1] and x[4, 0, 0] < 0 < x[4, -1, 0]
    assert background_indices(5) == [0, 1, 2, 3, 4] and len(background_indices(1000)) == 31


def test_clean_mask_drops_specks_but_keeps_a_tool_cut_in_two():
    m = np.zeros((40, 40), bool)
    m[:, :8] = True      # one half of a shaft
    m[:, 14:20] = True   # the other half, a bit thinner
    m[30, 35] = True     # a speck
    out = clean_mask(m, min_area_px=5)
    assert out[:, :8].all() and out[:, 14:20].all() and not out[30, 35]


@pytest.mark.parametrize("counts, n_val", [
    (10, 2),   # 20 % of 10
    (4, 0),    # floor(0.8) = 0 held out
    (1, 0),    # a single frame always trains
])
def test_holdout_split_per_video(counts, n_val):
    frames = {"A": list(range(counts)), "B": [100, 101]}
    split = holdout_split(frames, ["A"], val_fraction=0.2, seed=3)
    assert len(split.held_out) == n_val and len(split.train) == counts - n_val
    assert split.unseen == [100, 101]
    assert holdout_split(frames, ["A"], val_fraction=0.2, seed=3) == split


def test_scores_count_iou_on_visible_tools_and_tips():
    truth_mask = np.zeros((20, 20), bool)
    truth_mask[5:15, 5:15] = True
    truth = {"left": LabelRecord.from_mask(truth_mask, tool="left", tip_xy=(14.0, 14.0), status=LabelStatus.ACCEPTED),
             "right": LabelRecord.absent(tool="right", size_hw=(20, 20), status=LabelStatus.ABSENT)}
    half = truth_mask.copy()
    half[5:10] = False
    scores = score_predictions({"seen": [({"left": (half, (11.0, 10.0)), "right": (None, None)}, truth)]})
    assert scores["seen"]["iou_median"] == 0.5 and scores["seen"]["tip_px_median"] == 5.0
    assert scores["seen"]["per_tool"]["right"]["n_iou"] == 0 and scores["all"]["frames"] == 1


def test_checkpoint_round_trip_and_refusals():
    import torch

    torch.manual_seed(0)
    net = ToolNet(NetConfig(in_channels=5, widths=(4, 8, 8, 8))).eval()
    blob = checkpoint_bytes(net, work_wh=(32, 24), background=False, size_wh=(64, 48))
    seg = load_segmenter(blob)
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    out = seg.predict(rgb)
    assert set(out) == {"left", "right"} and seg.size_wh == (64, 48)
    with pytest.raises(ModelError, match="corrupt or truncated"):
        load_segmenter(blob[: len(blob) // 2])
    other = __import__("io").BytesIO()
    torch.save({"model": "something else"}, other)
    with pytest.raises(ModelError, match="not a labeltool learned model"):
        load_segmenter(other.getvalue())
    older = __import__("io").BytesIO()
    payload = torch.load(__import__("io").BytesIO(blob), weights_only=True)
    torch.save({**payload, "version": 1}, older)
    with pytest.raises(ModelError, match="older labeltool.*train it again"):
        load_segmenter(older.getvalue())


def test_loss_weights_count_tools_and_the_tip_neighbourhood():
    labels = np.zeros((20, 30), np.uint8)
    labels[5:10, :12] = 1
    w = loss_weights(labels, [(11.0, 7.0), None], tool_weight=3.0, tip_weight=5.0, tip_radius_px=2.0)
    assert w.dtype == np.float32 and w[0, 29] == 1.0 and w[6, 0] == 3.0
    assert w[7, 11] == 8.0 and w[7, 13] == 6.0, "within the radius: +5, on the tool or not"
    assert w[7, 14] == 1.0
    assert np.array_equal(loss_weights(labels, [], tool_weight=1.0, tip_weight=5.0, tip_radius_px=2.0),
                          np.ones((20, 30), np.float32))


def test_class_masks_equal_argmax_ties_included():
    rng = np.random.default_rng(2)
    prob = rng.integers(0, 4, (3, 30, 40)).astype(np.float32)  # many exact ties
    masks = class_masks(prob)
    winner = prob.argmax(0)
    assert np.array_equal(masks[1], winner == 1) and np.array_equal(masks[2], winner == 2)


def test_fused_network_gives_the_same_probabilities():
    import torch

    torch.manual_seed(1)
    net = ToolNet(NetConfig(in_channels=5, widths=(4, 8, 8, 8), full_res=4))
    net.train()
    net(torch.randn(2, 5, 24, 32))  # move the BatchNorm statistics off their defaults
    net.eval()
    x = torch.randn(1, 5, 24, 32)
    with torch.inference_mode():
        ref, fused = net(x), fused_for_inference(net)(x)
    assert torch.allclose(ref, fused, atol=1e-4)
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules()), "the original is left as it was"
