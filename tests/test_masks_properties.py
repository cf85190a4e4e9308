"""Property-based checks of the RLE helpers every package relies on."""

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from labeltool.masks import mask_iou, mask_to_rle, mask_to_xyxy, rle_area, rle_iou, rle_to_mask, rle_to_xyxy
from labeltool.record import LabelRecord

masks = st.integers(1, 40).flatmap(
    lambda h: st.integers(1, 40).flatmap(lambda w: arrays(np.bool_, (h, w)))
)


@settings(max_examples=200, deadline=None)
@given(masks)
def test_rle_round_trip_area_and_box(mask):
    rle = mask_to_rle(mask)
    assert isinstance(rle["counts"], str) and rle["size"] == list(mask.shape)
    np.testing.assert_array_equal(rle_to_mask(rle), mask)
    assert rle_area(rle) == int(mask.sum())
    assert rle_to_xyxy(rle) == mask_to_xyxy(mask)
    rec = LabelRecord(tool="left", rle=rle)
    assert LabelRecord.from_payload(rec.to_payload()).rle == rle


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 30), st.integers(1, 30), st.data())
def test_iou_is_symmetric_bounded_and_agrees(h, w, data):
    a = data.draw(arrays(np.bool_, (h, w)))
    b = data.draw(arrays(np.bool_, (h, w)))
    iou = mask_iou(a, b)
    assert 0.0 <= iou <= 1.0 and iou == mask_iou(b, a)
    assert abs(rle_iou(mask_to_rle(a), mask_to_rle(b)) - iou) < 1e-9
    assert mask_iou(a, a) == 1.0


@settings(max_examples=200, deadline=None)
@given(masks, st.data())
def test_rle_to_crop_is_the_mask_inside_the_box(mask, data):
    from labeltool.masks import rle_to_crop

    h, w = mask.shape
    x0 = data.draw(st.integers(0, w - 1))
    y0 = data.draw(st.integers(0, h - 1))
    x1 = data.draw(st.integers(x0 + 1, w))
    y1 = data.draw(st.integers(y0 + 1, h))
    crop = rle_to_crop(mask_to_rle(mask), (x0, y0, x1, y1))
    np.testing.assert_array_equal(crop, mask[y0:y1, x0:x1])
    assert crop.flags["C_CONTIGUOUS"]
