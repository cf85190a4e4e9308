"""Export instances/s and fidelity: labeltool's YOLO-seg export vs the common route.

The common route (what supervision/autodistill users do): write COCO JSON whose masks are
outer contours (``cv2.RETR_EXTERNAL``, as supervision's polygons and ultralytics' own RLE
decoding in ``convert_coco`` take them), then run
``ultralytics.data.converter.convert_coco(..., use_segments=True)``. Both routes run in
this process on the same store: synthetic ground-truth masks, every other one with a hole
punched in (an open jaw), accepted. Fidelity: every YOLO row rasterised as ultralytics does
(``fillPoly`` after ``int32`` truncation) against the stored mask.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from bench.common import Row, median

REPEAT = 5


def _label_from_gt(store, data: Path) -> set[tuple[str, int, str]]:
    """Accept ground-truth masks for every stored frame; punch a hole in every other instance."""
    from sqlalchemy import select

    from labeltool.record import TOOLS, LabelRecord, LabelStatus
    from labeltool.store.labels import save_label
    from labeltool.store.models import Frame, Video
    from labeltool.store.users import add_user
    from labeltool.synth import load_ground_truth

    holed: set[tuple[str, int, str]] = set()
    count = 0

    def write(session) -> None:
        nonlocal count
        user = add_user(session, "bench", "lead", "bench-password")
        for video in session.scalars(select(Video).order_by(Video.name)):
            gt = load_ground_truth(data, video.name)
            w, h = gt.size_wh
            for frame in session.scalars(select(Frame).where(Frame.video_id == video.id).order_by(Frame.index)):
                for k, tool in enumerate(TOOLS):
                    mask = gt.mask(frame.source_index, k)
                    if not mask.any():
                        record = LabelRecord.absent(tool=tool, size_hw=(h, w), status=LabelStatus.ABSENT)
                    else:
                        count += 1
                        if count % 2 == 0:
                            mask = _punch_hole(mask)
                            holed.add((video.name, frame.index, tool))
                        record = LabelRecord.from_mask(mask, tool=tool, status=LabelStatus.ACCEPTED)
                    save_label(session, record, frame_id=frame.id, expected_version=0, user_id=user.id)

    store.write(write)
    return holed


def _punch_hole(mask: np.ndarray) -> np.ndarray:
    dist = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
    out = np.ascontiguousarray(mask, dtype=np.uint8)
    cv2.circle(out, (int(x), int(y)), max(1, int(dist[y, x]) - 2), 0, -1)
    return out.astype(bool)


def _common_route(store, root: Path, *, images: bool, filters=None) -> Path:
    """COCO JSON with outer-contour polygons, then ultralytics' convert_coco (labels of ``filters``)."""
    from ultralytics.data.converter import convert_coco

    from labeltool.export import ExportFilters
    from labeltool.export.polygons import external_polygons
    from labeltool.export.service import select_for_export
    from labeltool.store.videos import frame_jpeg

    filters = filters or ExportFilters(split_all="train")
    ann_dir = root / "coco"
    ann_dir.mkdir(parents=True)
    with store.session() as session:
        selection = select_for_export(session, filters)
        images_json, anns = [], []
        for item in selection.items:
            h, w = item.size_hw
            images_json.append({"id": item.frame_id, "file_name": f"{item.stem}.jpg", "width": w, "height": h})
            if images:
                out = root / "images" / f"{item.stem}.jpg"
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_bytes(frame_jpeg(session, item.frame_id))
            for record in item.instances():
                polys = [p.reshape(-1).tolist() for p in external_polygons(record.mask) if len(p) >= 3]
                x0, y0, x1, y1 = record.bbox_xyxy
                anns.append({"id": record.label_id, "image_id": item.frame_id,
                             "category_id": filters.class_id(record.tool) + 1, "segmentation": polys,
                             "area": float((x1 - x0) * (y1 - y0)), "bbox": [x0, y0, x1 - x0, y1 - y0],
                             "iscrowd": 0})
    categories = [{"id": i + 1, "name": n} for i, n in enumerate(filters.class_names)]
    (ann_dir / "instances_train.json").write_text(
        json.dumps({"images": images_json, "annotations": anns, "categories": categories})
    )
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        convert_coco(str(ann_dir), str(root / "yolo"), use_segments=True, cls91to80=False)
    return root / "yolo" / "labels" / "train"


def _fidelity(store, label_dir_for, holed: set[tuple[str, int, str]], filters=None,
              every: int = 1) -> dict[str, list[float]]:
    """IoU of each row (rasterised as ultralytics does) vs the stored mask, by mask group
    (of every ``every``-th exported image)."""
    from labeltool.export import ExportFilters
    from labeltool.export.service import select_for_export
    from labeltool.export.yolo import seg_row_to_mask
    from labeltool.masks import mask_iou

    filters = filters or ExportFilters(split_all="train")
    ious: dict[str, list[float]] = {"all masks": [], "holed masks": [], "masks without holes": []}
    with store.session() as session:
        selection = select_for_export(session, filters)
    for item in selection.items[::every]:
        path = label_dir_for(item)
        rows = path.read_text().splitlines() if path.is_file() else []
        masks: dict[int, np.ndarray] = {}
        for row in rows:
            cls, mask = seg_row_to_mask(row, item.size_hw)
            masks[cls] = masks.get(cls, np.zeros(item.size_hw, dtype=bool)) | mask
        for record in item.instances():
            iou = mask_iou(masks.get(filters.class_id(record.tool), np.zeros(item.size_hw, bool)), record.mask)
            ious["all masks"].append(iou)
            group = "holed masks" if (item.video_name, item.frame_index, record.tool) in holed else "masks without holes"
            ious[group].append(iou)
    return ious


def run() -> list[Row]:
    from labeltool.export import ExportFilters, ExportOptions, export_dataset
    from labeltool.export.service import select_for_export
    from labeltool.ingest import ingest_path
    from labeltool.store import Store
    from labeltool.synth import generate_dataset

    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        generate_dataset(tmp / "data", n_videos=2, seed=5, duration_s=3.0)
        store = Store.open(f"sqlite:///{tmp}/bench.db")
        assert ingest_path(store, tmp / "data").ok
        holed = _label_from_gt(store, tmp / "data")
        filters = ExportFilters(split_all="train")
        n = store.read(lambda s: sum(len(i.instances()) for i in select_for_export(s, filters).items))

        timings: dict[str, list[float]] = {k: [] for k in ("ours", "ours_img", "common", "common_img")}
        for rep in range(REPEAT):
            for key, images in (("ours", False), ("ours_img", True)):
                t0 = time.perf_counter()
                result = export_dataset(store, tmp / f"{key}{rep}", fmt="yolo", filters=filters,
                                        options=ExportOptions(images=images, force=True))
                timings[key].append(time.perf_counter() - t0)
            for key, images in (("common", False), ("common_img", True)):
                t0 = time.perf_counter()
                common_dir = _common_route(store, tmp / f"{key}{rep}", images=images)
                timings[key].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        export_dataset(store, tmp / "coco", fmt="coco", filters=filters, options=ExportOptions(images=False))
        coco_s = time.perf_counter() - t0

        ours = _fidelity(store, lambda i: result.out / "labels" / "train" / f"{i.stem}.txt", holed)
        theirs = _fidelity(store, lambda i: common_dir / f"{i.stem}.txt", holed)
        store.close()

    rate = {k: n / median(v) for k, v in timings.items()}
    common = "COCO JSON + ultralytics convert_coco"
    note = f"{n} instances, {len(holed)} with a hole, median of {REPEAT}"
    rows = [
        Row("export", "yolo-seg export, labels only", rate["ours"], "instances/s", rate["common"], common, note),
        Row("export", "yolo-seg export, with images", rate["ours_img"], "instances/s", rate["common_img"],
            common + " (+ JPEGs)", note),
        Row("export", "coco export, labels only", n / coco_s, "instances/s", note="RLE, exact round trip checked"),
    ]
    for group in ("all masks", "holed masks", "masks without holes"):
        rows.append(Row("export", f"fidelity min IoU, {group}", min(ours[group]), "IoU", min(theirs[group]), common,
                        f"{len(ours[group])} instances"))
        rows.append(Row("export", f"fidelity median IoU, {group}", float(np.median(ours[group])), "IoU",
                        float(np.median(theirs[group])), common))
    return rows
