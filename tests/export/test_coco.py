"""COCO export, loaded and evaluated by pycocotools."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from labeltool.export import ExportFilters, ExportOptions, export_dataset
from labeltool.masks import rle_to_mask
from labeltool.store.labels import labels_for_frames
from tests.export.builders import SPECIAL, SPECIAL_VIDEO, files_bytes, n_holes, n_parts

QUIET = ExportOptions(progress=False)


@pytest.fixture
def coco_export(labelled_store, out_root):
    return labelled_store, export_dataset(labelled_store, out_root / "coco", fmt="coco", options=QUIET)


def _evaluate(gt, iou_type: str) -> np.ndarray:
    from pycocotools.cocoeval import COCOeval

    dets = [dict(a, score=1.0) for a in gt.dataset["annotations"]]
    with contextlib.redirect_stdout(io.StringIO()):
        dt = gt.loadRes(dets)
        ev = COCOeval(gt, dt, iou_type)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return ev.stats


@pytest.mark.parametrize("iou_type", ["segm", "bbox"])
def test_pycocotools_loads_it_and_the_export_against_itself_scores_ap_1(coco_export, iou_type):
    from pycocotools.coco import COCO

    _store, result = coco_export
    for split in ("train", "val"):
        with contextlib.redirect_stdout(io.StringIO()):
            gt = COCO(str(result.out / "annotations" / f"instances_{split}.json"))
        assert len(gt.getImgIds()) == result.manifest["counts"]["per_split"][split]["images"]
        assert len(gt.getAnnIds()) == result.manifest["counts"]["per_split"][split]["instances"]
        stats = _evaluate(gt, iou_type)
        assert stats[0] == pytest.approx(1.0) and stats[1] == pytest.approx(1.0)  # AP, AP50


def test_annotations_are_exact_instances_with_pixel_areas_and_tip_keypoints(coco_export):
    store, result = coco_export
    coco = json.loads((result.out / "annotations" / "instances_train.json").read_text())
    assert [c["name"] for c in coco["categories"]] == ["left_tool", "right_tool"]
    assert all(c["keypoints"] == ["tip"] for c in coco["categories"])
    frame_ids = [im["id"] for im in coco["images"]]
    stored = store.read(lambda s: labels_for_frames(s, frame_ids))
    by_id = {r.label_id: r for r in stored.values()}
    images = {im["id"]: im for im in coco["images"]}
    for ann in coco["annotations"]:
        record = by_id[ann["id"]]
        mask = rle_to_mask(ann["segmentation"])
        assert np.array_equal(mask, record.mask)  # exact RLE round trip
        assert ann["iscrowd"] == 0 and ann["area"] == int(mask.sum())
        ys, xs = np.nonzero(mask)
        assert ann["bbox"] == [xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()]
        assert ann["image_id"] == record.frame_id and images[ann["image_id"]]["width"] == 640
        assert ann["category_id"] == (1 if record.tool == "left" else 2)
        if record.tip_xy is None:
            assert ann["keypoints"] == [0, 0, 0] and ann["num_keypoints"] == 0
        else:
            assert ann["keypoints"] == [record.tip_xy[0], record.tip_xy[1], 2 if record.visible else 1]
        assert ann["source"] == "human" and ann["score"] is None and ann["status"] == "accepted"
    ids = [a["id"] for a in coco["annotations"]]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    assert [im["id"] for im in coco["images"]] == sorted(images)


def test_hard_masks_are_one_non_crowd_instance(coco_export):
    _store, result = coco_export
    coco = json.loads((result.out / "annotations" / "instances_train.json").read_text())
    names = {im["id"]: im["file_name"] for im in coco["images"]}
    anns = {(names[a["image_id"]], a["tool"]): a for a in coco["annotations"]}
    key = lambda kind: (f"{SPECIAL_VIDEO}_{SPECIAL[kind][0]:06d}.jpg", SPECIAL[kind][1])  # noqa: E731
    assert n_holes(rle_to_mask(anns[key("hole")]["segmentation"])) == 1
    assert n_parts(rle_to_mask(anns[key("parts")]["segmentation"])) >= 2
    assert anns[key("tiny")]["area"] == 2
    assert key("empty") not in anns  # decided empty: no annotation, the image stays
    assert key("empty")[0] in names.values()
    assert all(a["iscrowd"] == 0 for a in anns.values())


def test_same_store_gives_byte_identical_json_and_stable_ids(coco_export, out_root):
    store, first = coco_export
    second = export_dataset(store, out_root / "again", fmt="coco", options=QUIET)
    assert files_bytes(first.out, "annotations") == files_bytes(second.out, "annotations")
    assert first.manifest["content_sha256"] == second.manifest["content_sha256"]
    only_d = export_dataset(store, out_root / "d", fmt="coco",
                            filters=ExportFilters(videos=("Suturing_D001",)), options=QUIET)
    full_val = json.loads((first.out / "annotations" / "instances_val.json").read_text())
    part_val = json.loads((only_d.out / "annotations" / "instances_val.json").read_text())
    assert part_val["images"] == full_val["images"] and part_val["annotations"] == full_val["annotations"]
    assert not (only_d.out / "annotations" / "instances_train.json").exists()
    assert "no train split" in " ".join(only_d.warnings)
