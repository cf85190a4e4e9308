"""The shared label record and the RLE helpers it is built on."""

import numpy as np
import pytest
from pycocotools import mask as coco_mask

from labeltool.masks import mask_iou, mask_to_rle, mask_to_xyxy, rle_area, rle_iou, rle_to_mask, rle_to_xyxy
from labeltool.record import LabelRecord, LabelStatus


def _ring(h=48, w=64):
    m = np.zeros((h, w), bool)
    m[10:30, 10:40] = True
    m[15:25, 20:30] = False  # a hole
    return m


@pytest.mark.parametrize(
    "mask",
    [
        _ring(),                                      # a hole
        np.pad(np.ones((5, 5), bool), ((0, 43), (0, 59))),  # touching the top-left border
        np.zeros((48, 64), bool),                     # empty
        np.ones((48, 64), bool),                      # full frame
        (np.arange(48 * 64).reshape(48, 64) % 7 == 0),  # many parts
    ],
)
def test_rle_round_trip_is_exact(mask):
    rle = mask_to_rle(mask)
    assert isinstance(rle["counts"], str)
    assert rle["size"] == [48, 64]
    np.testing.assert_array_equal(rle_to_mask(rle), mask)
    assert rle_area(rle) == int(mask.sum())
    assert rle_to_xyxy(rle) == mask_to_xyxy(mask)


def test_rle_matches_pycocotools_encoding():
    mask = _ring()
    ours = mask_to_rle(mask)
    theirs = coco_mask.encode(np.asfortranarray(mask.astype(np.uint8)))
    assert ours["counts"].encode() == theirs["counts"]


def test_bad_masks_are_refused_with_the_fix():
    with pytest.raises(ValueError, match="2-D"):
        mask_to_rle(np.zeros((4, 4, 3), bool))
    with pytest.raises(ValueError, match="dtype float"):
        mask_to_rle(np.zeros((4, 4), float))
    with pytest.raises(ValueError, match="only 0 and 1"):
        mask_to_rle(np.full((4, 4), 255, np.uint8))


def test_iou_helpers_agree():
    a = np.zeros((20, 20), bool)
    a[0:10, 0:10] = True
    b = np.zeros((20, 20), bool)
    b[5:15, 5:15] = True
    assert mask_iou(a, b) == pytest.approx(25 / 175)
    assert rle_iou(mask_to_rle(a), mask_to_rle(b)) == pytest.approx(25 / 175)
    empty = np.zeros((20, 20), bool)
    assert mask_iou(empty, empty) == 1.0 and rle_iou(mask_to_rle(empty), mask_to_rle(empty)) == 1.0


def test_record_derives_box_area_and_tip_in_mask():
    rec = LabelRecord.from_mask(_ring(), tool="left", tip_xy=(12, 12), score=0.5, source="classical")
    assert rec.bbox_xyxy == (10.0, 10.0, 40.0, 30.0)
    assert rec.area == int(_ring().sum())
    assert rec.tip_in_mask is True
    assert rec.with_changes(tip_xy=(25, 20)).tip_in_mask is False  # in the hole
    again = LabelRecord.from_payload(rec.to_payload())
    assert again.to_payload() == rec.to_payload()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"tool": "middle"}, "unknown tool .middle.; choose left or right"),
        ({"tip_xy": (64, 3)}, "outside the 64x48 frame"),
        ({"tip_xy": (-1, 3)}, "outside"),
        ({"tip_xy": (float("nan"), 3)}, "finite"),
        ({"score": 1.5}, r"\[0, 1\]"),
        ({"status": "maybe"}, "maybe"),
    ],
)
def test_record_validates_once_with_clear_errors(kwargs, match):
    base = {"tool": "right", "tip_xy": (3, 3)}
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        LabelRecord.from_mask(_ring(), **base)


def test_absent_record_is_empty_and_invisible():
    rec = LabelRecord.absent(tool="right", size_hw=(48, 64), status=LabelStatus.ABSENT)
    assert rec.is_empty and not rec.visible and rec.bbox_xyxy is None and rec.tip_xy is None
