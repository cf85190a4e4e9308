"""Weight-free click-to-refine (GrabCut) and optical-flow propagation on real synthetic frames."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.masks import mask_iou
from labeltool.refine import RefineError, flow_propagate, grabcut_refine, refine_mask
from labeltool.refine.propagate import warp_mask, warp_point

from tests.ui.conftest import _bad_mask

B = "Suturing_B001"


@pytest.fixture(scope="module")
def frames(ingested_db, synth_dir):
    """Stored RGB frames of one video with its ground-truth masks and tips at stored indices."""
    from labeltool.store import Store
    from labeltool.store.videos import frame_rgb, get_frame, get_video
    from labeltool.synth import load_ground_truth

    store = Store.open(f"sqlite:///{ingested_db}", migrate=False)
    gt = load_ground_truth(synth_dir, B)

    def _read(s):
        v = get_video(s, B)
        out = []
        for i in range(v.frame_count):
            f = get_frame(s, v.id, i)
            out.append((frame_rgb(s, f.id), f.source_index))
        return out

    rows = store.read(_read)
    store.close()
    rgbs = [r for r, _ in rows]
    masks = np.stack([[gt.mask(src, t) for t in (0, 1)] for _, src in rows])  # (N, 2, H, W)
    tips = np.stack([gt.tip_xy[src] for _, src in rows])  # (N, 2, 2)
    return rgbs, masks, tips


def _clicks(cur, gt):
    """One positive click in the largest miss and one negative click in the largest spill."""
    fy, fx = np.nonzero(gt & ~cur)
    py, px = np.nonzero(cur & ~gt)
    pos = [(float(fx[len(fx) // 2]), float(fy[len(fy) // 2]))] if fx.size else []
    neg = [(float(px[len(px) // 2]), float(py[len(py) // 2]))] if px.size else []
    return pos, neg


def test_grabcut_refinement_moves_proposals_towards_the_true_mask(frames):
    rgbs, masks, _ = frames
    before, after = [], []
    for i in range(0, len(rgbs), 4):
        for t in (0, 1):
            gt = masks[i, t]
            if gt.sum() < 200:
                continue
            cur = _bad_mask(gt)
            pos, neg = _clicks(cur, gt)
            out = grabcut_refine(rgbs[i], cur, pos, neg, exclude=_bad_mask(masks[i, 1 - t]))
            assert all(out[int(y), int(x)] for x, y in pos) and not any(out[int(y), int(x)] for x, y in neg)
            before.append(mask_iou(cur, gt))
            after.append(mask_iou(out, gt))
    assert len(before) >= 8
    assert np.mean(after) > np.mean(before) + 0.08, (np.mean(before), np.mean(after))
    assert np.mean(np.array(after) >= np.array(before)) >= 0.8


@pytest.mark.parametrize(
    "pos, neg, mask_empty, fragment",
    [
        ([], [], False, "at least one positive or negative click"),   # nothing to go on
        ([], [(5.0, 5.0)], True, "add a positive click on the tool"),  # empty mask, only a negative click
        ([(640.0, 3.0)], [], False, "outside the 640x480 frame"),      # click off the image
        ([(3.0, float("nan"))], [], False, "outside the 640x480 frame"),  # not a number
    ],
)
def test_refine_rejects_unusable_clicks(frames, pos, neg, mask_empty, fragment):
    rgbs, masks, _ = frames
    mask = np.zeros_like(masks[0, 0]) if mask_empty else masks[0, 0]
    with pytest.raises(RefineError, match=fragment):
        refine_mask(rgbs[0], mask, pos, neg)


def test_refine_rejects_a_mask_of_the_wrong_size(frames):
    rgbs, _, _ = frames
    with pytest.raises(RefineError, match="reload the frame"):
        grabcut_refine(rgbs[0], np.zeros((240, 320), bool), [(10.0, 10.0)], [])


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
