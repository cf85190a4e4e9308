"""The SAM 2 wrapper the UI calls: from_pretrained, set_image once, cheap predict, propagate."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.propose.hub import MissingWeightsError, ProposerError
from labeltool.propose.sam2_backend import Sam2Segmenter


@pytest.fixture(scope="module")
def segmenter(tiny_sam2_dir):
    return Sam2Segmenter.from_pretrained(str(tiny_sam2_dir), device="cpu")


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(3)
    return [rng.integers(0, 255, (480, 640, 3), dtype=np.uint8) for _ in range(4)]


def test_predict_before_set_image_names_the_fix(tiny_sam2_dir):
    fresh = Sam2Segmenter.from_pretrained(str(tiny_sam2_dir), device="cpu")
    with pytest.raises(ProposerError, match=r"An image must be set with \.set_image\(\.\.\.\) before mask prediction"):
        fresh.predict(box_xyxy=(10, 10, 100, 100))


def test_set_image_then_box_and_point_prompts(segmenter, frames):
    segmenter.set_image(frames[0])
    by_box = segmenter.predict(box_xyxy=(100, 50, 300, 250))
    by_points = segmenter.predict(points_xy=[(200, 150), (20, 20)], point_labels=[1, 0])
    one_point = segmenter.predict(points_xy=[(200, 150)])
    for mask in (by_box, by_points, one_point):
        assert mask.shape == (480, 640) and mask.dtype == bool
    masks, scores = segmenter.predict_candidates(box_xyxy=(100, 50, 300, 250), multimask=True)
    assert masks.shape == (3, 480, 640) and scores.shape == (3,)
    # predict reuses the stored embedding: the same prompt gives the same mask
    assert np.array_equal(by_box, segmenter.predict(box_xyxy=(100, 50, 300, 250)))


def test_bad_prompts_are_clear_errors(segmenter, frames):
    segmenter.set_image(frames[0])
    with pytest.raises(ValueError, match="give box_xyxy and/or points_xy"):
        segmenter.predict()
    with pytest.raises(ValueError, match="one label per point"):
        segmenter.predict(points_xy=[(1, 1), (2, 2)], point_labels=[1])
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8 RGB"):
        segmenter.set_image(np.zeros((48, 64), np.uint8))


def test_propagate_a_mask_through_frames(segmenter, frames):
    first = np.zeros((480, 640), bool)
    first[100:200, 150:300] = True
    masks = segmenter.propagate(frames, first)
    assert len(masks) == len(frames)
    assert all(m.shape == (480, 640) and m.dtype == bool for m in masks)
    with pytest.raises(ValueError, match="first_mask is"):
        segmenter.propagate(frames, first[:10])


def test_missing_local_folder_and_offline_hub_id(tmp_path, monkeypatch):
    with pytest.raises(MissingWeightsError, match="does not exist; pass an existing save_pretrained folder with --sam2"):
        Sam2Segmenter.from_pretrained(str(tmp_path / "nope"), device="cpu")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    with pytest.raises(MissingWeightsError) as err:
        Sam2Segmenter.from_pretrained("facebook/sam2.1-hiera-tiny-not-downloaded", device="cpu")
    msg = str(err.value)
    assert "facebook/sam2.1-hiera-tiny-not-downloaded" in msg and "--sam2" in msg and "\n" not in msg
