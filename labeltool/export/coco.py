"""COCO instances JSON (one file per split), pure converters first.

Every annotation is one tool instance:

- ``segmentation``: the stored compressed RLE as is (``{"size": [H, W], "counts": str}``),
  ``iscrowd`` 0 (a holed or multi-part mask is still one ordinary instance);
- ``area``: the mask's pixel count; ``bbox``: ``[x, y, w, h]`` of the mask
  (``pycocotools.mask.toBbox``), never a box area;
- ``keypoints``: ``[tip_x, tip_y, v]`` with ``v`` = 2 visible, 1 tip known but the tool not
  visible (an *occluded* tool), 0 no tip (``[0, 0, 0]``); ``num_keypoints`` counts ``v > 0``;
- labeltool fields: ``tool``, ``occluded``, ``status``, ``source`` (``"human"`` or the proposer)
  and ``score`` (the proposer's, ``null`` for human labels), so pseudo-labels stay tagged;
  images carry ``difficult`` (the frame is flagged difficult).

Ids are stable: ``image.id`` is the store's frame id, ``annotation.id`` its label id;
images and annotations are sorted by id and keys sorted, so the same store gives the same
bytes. Categories: ``left_tool`` (1) and ``right_tool`` (2), or ``tool`` (1) with a single
class, each with keypoints ``["tip"]``.
"""

from __future__ import annotations

import json
from typing import Any

from labeltool.export.selection import ExportFilters, ExportItem
from labeltool.record import LabelRecord


def _tip_keypoints(record: LabelRecord) -> list[float | int]:
    if record.tip_xy is None:
        return [0, 0, 0]
    return [float(record.tip_xy[0]), float(record.tip_xy[1]), 2 if record.visible else 1]


def categories(filters: ExportFilters) -> list[dict[str, Any]]:
    return [
        {"id": i + 1, "name": name, "supercategory": "tool", "keypoints": ["tip"], "skeleton": []}
        for i, name in enumerate(filters.class_names)
    ]


def item_to_coco_image(item: ExportItem) -> dict[str, Any]:
    h, w = item.size_hw
    return {
        "id": item.frame_id,
        "file_name": f"{item.stem}.jpg",
        "width": w,
        "height": h,
        "video": item.video_name,
        "frame_index": item.frame_index,
        "source_frame_index": item.source_index,
        "difficult": item.difficult,
    }


def record_to_coco_annotation(
    record: LabelRecord, *, image_id: int, category_id: int
) -> dict[str, Any] | None:
    """One COCO annotation for a non-empty mask (``None`` for an empty one)."""
    box = record.bbox_xyxy
    if box is None:
        return None
    if record.label_id is None:
        raise ValueError("the record has no label_id; read it from the store (labels_for_frames)")
    x0, y0, x1, y1 = box
    kpts = _tip_keypoints(record)
    h, w = record.size_hw
    return {
        "id": record.label_id,
        "image_id": image_id,
        "category_id": category_id,
        "segmentation": {"size": [h, w], "counts": record.rle["counts"]},
        "area": record.area,
        "bbox": [x0, y0, x1 - x0, y1 - y0],
        "iscrowd": 0,
        "keypoints": kpts,
        "num_keypoints": int(kpts[2] > 0),
        "tool": record.tool,
        "occluded": record.occluded,
        "status": record.status.value,
        "source": record.source,
        "score": record.score,
    }


def items_to_coco(items: list[ExportItem], *, filters: ExportFilters) -> dict[str, Any]:
    """The instances dict of one split."""
    from labeltool.export.manifest import labeltool_version

    images = sorted((item_to_coco_image(i) for i in items), key=lambda d: d["id"])
    annotations = []
    for item in items:
        for record in item.instances():
            ann = record_to_coco_annotation(
                record, image_id=item.frame_id, category_id=filters.class_id(record.tool) + 1
            )
            if ann is not None:
                annotations.append(ann)
    annotations.sort(key=lambda a: a["id"])
    return {
        "info": {"description": "labeltool export (tool instances with tooltip keypoints)", "version": labeltool_version()},
        "licenses": [],
        "categories": categories(filters),
        "images": images,
        "annotations": annotations,
    }


def coco_to_json_bytes(coco: dict[str, Any]) -> bytes:
    """Canonical bytes: sorted keys, compact separators, trailing newline."""
    return (json.dumps(coco, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")
