"""YOLO-seg and YOLO-pose exports, read back by ultralytics' own label loader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from labeltool.export import ExportFilters, ExportOptions, export_dataset
from labeltool.masks import mask_iou
from labeltool.record import TOOLS
from tests.export.builders import SPECIAL, SPECIAL_VIDEO, files_bytes, n_holes, n_parts, stored_labels

QUIET = ExportOptions(progress=False)


def ultralytics_rows(out: Path, split: str, *, pose: bool = False) -> dict[str, tuple]:
    """Run ultralytics' verify_image_label on every image of a split; stem -> its result."""
    from ultralytics.data.utils import verify_image_label

    data = yaml.safe_load((out / "data.yaml").read_text())
    results = {}
    for image in sorted((out / "images" / split).glob("*.jpg")):
        label = out / "labels" / split / f"{image.stem}.txt"
        args = (str(image), str(label), "", pose, data["nc"], 1 if pose else 0, 3 if pose else 0, False)
        results[image.stem] = verify_image_label(args)
    return results


@pytest.fixture
def yolo_export(labelled_store, out_root):
    result = export_dataset(labelled_store, out_root / "yolo", fmt="yolo", options=QUIET)
    return labelled_store, result


def test_every_label_file_loads_in_ultralytics_and_matches_the_stored_masks(yolo_export):
    from ultralytics.data.utils import polygon2mask

    store, result = yolo_export
    out = result.out
    ious, n_rows = [], 0
    for split in ("train", "val"):
        for stem, res in ultralytics_rows(out, split).items():
            im_file, lb, shape, segments, _kpts, nm, nf, ne, nc, msg = res
            assert nc == 0 and nm == 0 and msg == "", f"{stem}: ultralytics says {msg!r}"
            assert tuple(shape) == (480, 640)
            labels, _jpeg = stored_labels(store, stem)
            instances = [r for t, r in labels.items() if not r.is_empty and r.status.value != "absent"]
            assert len(segments) == len(lb) == len(instances), f"{stem}: one row per instance"
            assert ne == (1 if not instances else 0)
            for row_cls, segment, record in zip(lb[:, 0], segments, instances):
                assert int(row_cls) == TOOLS.index(record.tool)
                back = polygon2mask((480, 640), [(segment * np.array([640, 480])).reshape(-1)], color=1)
                ious.append(mask_iou(back.astype(bool), record.mask))
                n_rows += 1
    assert n_rows == result.manifest["counts"]["instances"] > 100
    assert min(ious) >= 0.98 and float(np.median(ious)) == 1.0
    assert result.fidelity.min_iou == pytest.approx(min(ious))


@pytest.mark.parametrize("kind", ["hole", "parts", "tiny", "empty", "tip_outside"])
def test_hard_masks_stay_one_instance(yolo_export, kind):
    from ultralytics.data.utils import polygon2mask

    store, result = yolo_export
    index, tool = SPECIAL[kind]
    stem = f"{SPECIAL_VIDEO}_{index:06d}"
    labels, _ = stored_labels(store, stem)
    record = labels[tool]
    rows = (result.out / "labels" / "train" / f"{stem}.txt").read_text().splitlines()
    mine = [r for r in rows if int(r.split()[0]) == TOOLS.index(tool)]
    if kind == "empty":
        assert record.is_empty and mine == []  # decided, but no instance
        return
    assert len(mine) == 1, f"{kind}: {len(mine)} rows for one instance"
    xy = np.array(mine[0].split()[1:], dtype=np.float64).reshape(-1, 2)
    assert xy.min() >= 0.0 and xy.max() <= 1.0
    back = polygon2mask((480, 640), [(xy * [640, 480]).reshape(-1)], color=1).astype(bool)
    if kind == "hole":
        assert n_holes(record.mask) >= 1 and n_holes(back) == n_holes(record.mask)
        assert np.array_equal(back, record.mask)
    elif kind == "parts":
        assert n_parts(record.mask) >= 2 and not (record.mask & ~back).any()
        assert mask_iou(back, record.mask) > 0.98
    elif kind == "tiny":
        assert record.area == 2 and np.array_equal(back, record.mask)
    else:  # the tip is not part of the polygon
        assert record.tip_in_mask is False and np.array_equal(back, record.mask)


def test_masks_touching_the_border_are_exact(yolo_export):
    store, result = yolo_export
    touching = 0
    for path in sorted((result.out / "labels" / "val").glob("*.txt")):
        labels, _ = stored_labels(store, path.stem)
        for record in labels.values():
            m = record.mask
            if m.any() and (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any()):
                touching += 1
    assert touching > 10
    below = [i for i in result.fidelity.instances if i.key.startswith("val/") and i.iou < 1.0]
    assert below == []  # ground-truth tools are single parts: exact, border or not


def test_dataset_builds_in_ultralytics_without_corrupt_or_dropped_labels(yolo_export):
    from ultralytics.data.dataset import YOLODataset

    _store, result = yolo_export
    data = yaml.safe_load((result.out / "data.yaml").read_text())
    assert data["names"] == {0: "left_tool", 1: "right_tool"} and data["nc"] == 2
    for split in ("train", "val"):
        ds = YOLODataset(img_path=str(result.out / data[split]), data=data, task="segment", imgsz=160,
                         augment=False, batch_size=4)
        expected = result.manifest["counts"]["per_split"][split]
        assert len(ds.labels) == expected["images"]
        assert sum(len(lb["cls"]) for lb in ds.labels) == expected["instances"]
        sample = ds[0]
        assert sample["masks"].shape[-2:] == (40, 40) and sample["img"].shape[0] == 3


def test_images_are_the_stored_jpeg_bytes_and_videos_never_straddle_splits(yolo_export):
    store, result = yolo_export
    seen: dict[str, set] = {}
    for image in sorted((result.out / "images").rglob("*.jpg")):
        split = image.parent.name
        video = image.stem.rsplit("_", 1)[0]
        seen.setdefault(video, set()).add(split)
        if image.stem.endswith(("_000000", "_000029")):
            assert image.read_bytes() == stored_labels(store, image.stem)[1]
    assert seen == {"Suturing_B001": {"train"}, "Suturing_C001": {"train"}, "Suturing_D001": {"val"}}


def test_same_store_gives_byte_identical_label_files(yolo_export, out_root):
    store, first = yolo_export
    second = export_dataset(store, out_root / "again", fmt="yolo", options=QUIET)
    labels_only = export_dataset(store, out_root / "no-images", fmt="yolo",
                                 options=ExportOptions(progress=False, images=False))
    a, b = files_bytes(first.out, "labels"), files_bytes(second.out, "labels")
    assert a == b and len(a) == 90
    assert (first.out / "data.yaml").read_bytes() == (second.out / "data.yaml").read_bytes()
    assert files_bytes(labels_only.out, "labels") == a and not (labels_only.out / "images").exists()
    for key in ("content_sha256", "label_files_sha256", "counts", "store", "fidelity"):
        assert first.manifest[key] == second.manifest[key], key
    assert labels_only.manifest["label_files_sha256"] == first.manifest["label_files_sha256"]
    assert labels_only.manifest["content_sha256"] != first.manifest["content_sha256"]


def test_single_class_and_manifest_counts(labelled_store, out_root):
    result = export_dataset(labelled_store, out_root / "one", fmt="yolo",
                            filters=ExportFilters(single_class=True), options=QUIET)
    data = yaml.safe_load((result.out / "data.yaml").read_text())
    assert data["names"] == {0: "tool"} and data["nc"] == 1
    classes = {r.split()[0] for p in (result.out / "labels").rglob("*.txt") for r in p.read_text().splitlines()}
    assert classes == {"0"}
    counts = result.manifest["counts"]
    assert counts["per_split"]["train"]["videos"] == ["Suturing_B001", "Suturing_C001"]
    assert counts["images"] == 90 and counts["tips_outside_mask"] >= 1
    assert result.manifest["store"]["labels_exported"] == 180 and result.manifest["store"]["max_revision_id"] == 180


def test_pose_rows_hold_the_mask_box_and_the_tip(labelled_store, out_root):
    result = export_dataset(labelled_store, out_root / "pose", fmt="yolo-pose", options=QUIET)
    data = yaml.safe_load((result.out / "data.yaml").read_text())
    assert data["kpt_shape"] == [1, 3] and data["flip_idx"] == [0]
    checked = 0
    for split in ("train", "val"):
        for stem, res in ultralytics_rows(result.out, split, pose=True).items():
            _im, lb, _shape, _seg, kpts, nm, _nf, _ne, nc, msg = res
            assert nc == 0 and nm == 0 and msg == "", f"{stem}: {msg}"
            labels, _ = stored_labels(labelled_store, stem)
            instances = [r for r in labels.values() if not r.is_empty and r.status.value != "absent"]
            assert len(lb) == len(instances)
            for row, kpt, record in zip(lb, kpts, instances):
                x0, y0, x1, y1 = record.bbox_xyxy
                assert row[1:] == pytest.approx([(x0 + x1) / 1280, (y0 + y1) / 960, (x1 - x0) / 640, (y1 - y0) / 480],
                                                abs=1e-6)
                if record.tip_xy is None:
                    assert kpt[0, 2] == 0
                else:
                    assert kpt[0, :2] * [640, 480] == pytest.approx(record.tip_xy, abs=1e-3)
                    assert kpt[0, 2] == (2 if record.visible else 1)
                checked += 1
    assert checked == result.manifest["counts"]["instances"]
    assert result.fidelity.min_iou > 0.999
