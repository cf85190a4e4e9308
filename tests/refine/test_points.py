"""Weight-free click-to-refine (GrabCut) on real synthetic frames: better masks, clear refusals."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.masks import mask_iou
from labeltool.refine import RefineError, grabcut_refine, refine_mask
from tests.curate.builders import bad_mask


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
            cur = bad_mask(gt)
            pos, neg = _clicks(cur, gt)
            out = grabcut_refine(rgbs[i], cur, pos, neg, exclude=bad_mask(masks[i, 1 - t]))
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
