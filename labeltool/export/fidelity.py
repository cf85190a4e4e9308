"""Fidelity: every exported instance read back the way its consumer reads it, against the store.

- YOLO-seg: each row is rasterised as ultralytics does (``polygon_to_mask``) and compared
  with the stored mask (IoU). Holes and touching parts come back exactly; a bridge between
  separate parts costs the background pixels it crosses.
- YOLO-pose: the row's box against the mask's box (IoU) and the tip against the stored tip.
- COCO: the written JSON is parsed again; every RLE must be the stored one (same counts
  string and size, hence the same pixels), read by pycocotools to the stored area, and
  carry the stored ``area`` and ``bbox``; otherwise the export fails.

Masks are decoded once per instance and only inside the instance's box (a tool covers a
fraction of the frame): the converter and the read-back share that crop.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from labeltool.export.polygons import polygon_to_crop
from labeltool.export.selection import ExportError, ExportItem
from labeltool.export.yolo import pose_row_to_box_tip, seg_row_to_polygon
from labeltool.masks import mask_iou, rle_area, rle_to_crop
from labeltool.record import LabelRecord


@dataclass(frozen=True)
class InstanceFidelity:
    key: str  # "<split>/<stem>"
    tool: str
    iou: float
    tip_error_px: float | None = None
    tip_in_mask: bool | None = None  # None without a tip


@dataclass
class FidelityReport:
    """Per-instance IoU of what a loader reads back against the stored mask."""

    measure: str
    threshold: float
    instances: list[InstanceFidelity] = field(default_factory=list)

    @property
    def ious(self) -> list[float]:
        return [i.iou for i in self.instances]

    @property
    def min_iou(self) -> float | None:
        return min(self.ious) if self.instances else None

    @property
    def median_iou(self) -> float | None:
        return float(statistics.median(self.ious)) if self.instances else None

    def below(self) -> list[InstanceFidelity]:
        return sorted((i for i in self.instances if i.iou < self.threshold), key=lambda i: (i.iou, i.key, i.tool))

    @property
    def ok(self) -> bool:
        return not self.below()

    def summary(self) -> str:
        if not self.instances:
            return f"fidelity ({self.measure}): no instances"
        return (
            f"fidelity ({self.measure}): {len(self.instances)} instances, min IoU {self.min_iou:.4f}, "
            f"median {self.median_iou:.4f}, {len(self.below())} below {self.threshold:g}"
        )

    def failure_message(self, limit: int = 5) -> str:
        worst = ", ".join(f"{i.key} {i.tool} IoU {i.iou:.3f}" for i in self.below()[:limit])
        return (
            f"{len(self.below())} instance(s) read back below IoU {self.threshold:g} ({worst}); "
            "these masks have far-apart parts joined by bridges or specks: clean the masks in the "
            "editor, lower --min-iou, or pass --force to export anyway (nothing was written)"
        )

    def to_dict(self) -> dict[str, Any]:
        tips = [i.tip_error_px for i in self.instances if i.tip_error_px is not None]
        return {
            "measure": self.measure,
            "threshold": self.threshold,
            "instances": len(self.instances),
            "min_iou": self.min_iou,
            "median_iou": self.median_iou,
            "below_threshold": [
                {"file": i.key, "tool": i.tool, "iou": round(i.iou, 6)} for i in self.below()
            ],
            "max_tip_error_px": max(tips) if tips else None,
        }


def _box_iou(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union) if union > 0 else 1.0


def _tip_in_mask(record: LabelRecord) -> bool | None:
    return record.tip_in_mask  # from the RLE's runs, no decoding


def decode_instances(item: ExportItem) -> dict[str, np.ndarray]:
    """The stored masks of an item's instances inside their boxes (``rle_to_crop``), once, by tool."""
    return {r.tool: rle_to_crop(r.rle, r.bbox_xyxy) for r in item.instances()}


def _window(crop: np.ndarray, box: tuple[float, ...], origin_xy: tuple[int, int], shape_hw: tuple[int, int]) -> np.ndarray:
    """The stored mask over the window at ``origin_xy`` of ``shape_hw``, from its crop in ``box``."""
    out = np.zeros(shape_hw, dtype=bool)
    bx, by = int(box[0]) - origin_xy[0], int(box[1]) - origin_xy[1]
    ys, xs = slice(max(by, 0), max(min(by + crop.shape[0], shape_hw[0]), 0)), slice(
        max(bx, 0), max(min(bx + crop.shape[1], shape_hw[1]), 0))
    out[ys, xs] = crop[ys.start - by:ys.stop - by, xs.start - bx:xs.stop - bx]
    return out


def yolo_fidelity(
    item: ExportItem, text: str, *, task: str, masks: dict[str, np.ndarray] | None = None
) -> list[InstanceFidelity]:
    """Read one label file back and score each row against the stored label it came from.

    ``masks`` are the stored masks inside their boxes, by tool (:func:`decode_instances`),
    decoded here if absent.
    """
    masks = masks if masks is not None else decode_instances(item)
    rows = [r for r in text.splitlines() if r.strip()]
    instances = item.instances()
    if len(rows) != len(instances):
        raise ExportError(
            f"{item.stem}: {len(rows)} label rows for {len(instances)} instances; this is a labeltool "
            "bug, please report it with the store"
        )
    key = f"{item.split}/{item.stem}"
    out = []
    h, w = item.size_hw
    for row, record in zip(rows, instances):
        stored = masks[record.tool]
        if task == "segment":
            _cls, xy = seg_row_to_polygon(row, (w, h))
            crop, (x0, y0) = polygon_to_crop(xy, (h, w), record.bbox_xyxy)
            window = _window(stored, record.bbox_xyxy, (x0, y0), crop.shape)
            out.append(InstanceFidelity(key=key, tool=record.tool, iou=mask_iou(crop, window),
                                        tip_in_mask=_tip_in_mask(record)))
        else:
            _cls, box, tip, _v = pose_row_to_box_tip(row, (w, h))
            err = None
            if record.tip_xy is not None and tip is not None:
                err = float(np.hypot(tip[0] - record.tip_xy[0], tip[1] - record.tip_xy[1]))
            out.append(InstanceFidelity(key=key, tool=record.tool, iou=_box_iou(box, record.bbox_xyxy),
                                        tip_error_px=err, tip_in_mask=_tip_in_mask(record)))
    return out


def coco_fidelity(payload: bytes, items: list[ExportItem], *, split: str) -> list[InstanceFidelity]:
    """Parse written COCO bytes and demand an exact RLE, area and box round trip."""
    coco = json.loads(payload)
    by_label = {r.label_id: (item, r) for item in items for r in item.instances()}
    out = []
    if len(coco["annotations"]) != len(by_label):
        raise ExportError(f"instances_{split}.json holds {len(coco['annotations'])} annotations for {len(by_label)} instances")
    for ann in coco["annotations"]:
        item, record = by_label[ann["id"]]
        seg = ann["segmentation"]
        # the same RLE string and size as stored means the same pixels, exactly; pycocotools
        # reads it (its own area of the written RLE) to the stored area
        exact = seg["counts"] == record.rle["counts"] and tuple(seg["size"]) == record.size_hw
        box = record.bbox_xyxy
        if (not exact or ann["area"] != record.area or ann["iscrowd"] != 0 or rle_area(seg) != record.area
                or ann["bbox"] != [box[0], box[1], box[2] - box[0], box[3] - box[1]]):
            raise ExportError(
                f"COCO annotation {ann['id']} ({item.stem} {record.tool}) does not round-trip exactly; "
                "this is a labeltool bug, please report it"
            )
        out.append(InstanceFidelity(key=f"{split}/{item.stem}", tool=record.tool, iou=1.0,
                                    tip_in_mask=_tip_in_mask(record)))
    return out
