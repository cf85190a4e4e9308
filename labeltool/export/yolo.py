"""YOLO-seg and YOLO-pose label rows (ultralytics' text format), pure converters first.

Segmentation row: ``class x1 y1 x2 y2 ...``: exactly **one row per instance**, the polygon
of :func:`labeltool.export.polygons.mask_to_polygon` (holes and parts joined by zero-width
bridges), normalised to ``[0, 1]`` with 6 decimals.

Pose row: ``class cx cy w h tip_x tip_y v``: the box from the mask (normalised centre and
size), one ``tip`` keypoint with visibility ``v`` = 2 (visible), 1 (tip known, tool marked not
visible) or 0 (no tip: ``0 0 0``); an *occluded* tool gets 1. A tip outside the mask is written where it is.

One label file per image, rows in tool order (left, right); an image whose tools are all
absent gets an empty file (a background image). No timestamps: the same labels give the
same bytes.
"""

from __future__ import annotations

import numpy as np

from labeltool.export.polygons import denormalise_xy, mask_to_polygon, normalise_xy, polygon_to_mask
from labeltool.export.selection import ExportFilters, ExportItem
from labeltool.record import LabelRecord

TASKS = ("segment", "pose")
DECIMALS = 6
_REEXPORT = "the label file is damaged or not labeltool's: export it again (labeltool export yolo|yolo-pose)"


_FMT = f"{{:.{DECIMALS}f}}".format


def _fmt(values: np.ndarray) -> str:
    return " ".join(map(_FMT, np.asarray(values, dtype=np.float64).reshape(-1).tolist()))


def _tip_visibility(record: LabelRecord) -> int:
    if record.tip_xy is None:
        return 0
    return 2 if record.visible else 1


# -- record → row ---------------------------------------------------------------------------
def record_to_seg_row(record: LabelRecord, *, class_id: int, mask: np.ndarray | None = None) -> str | None:
    """One YOLO-seg row for the record's mask (``mask``: it decoded, if at hand), ``None`` if empty."""
    box = record.bbox_xyxy
    if box is None:
        return None
    polygon = mask_to_polygon(record.mask if mask is None else mask, box)
    if polygon is None:
        return None
    h, w = record.size_hw
    return f"{class_id} {_fmt(normalise_xy(polygon, (w, h)))}"


def record_to_pose_row(record: LabelRecord, *, class_id: int, mask: np.ndarray | None = None) -> str | None:
    """One YOLO-pose row (mask box + tip keypoint), or ``None`` for an empty mask."""
    box = record.bbox_xyxy
    if box is None:
        return None
    h, w = record.size_hw
    x0, y0, x1, y1 = box
    xywh = np.clip([(x0 + x1) / 2 / w, (y0 + y1) / 2 / h, (x1 - x0) / w, (y1 - y0) / h], 0.0, 1.0)
    v = _tip_visibility(record)
    tip = normalise_xy(np.array(record.tip_xy), (w, h)) if record.tip_xy is not None else np.zeros(2)
    return f"{class_id} {_fmt(xywh)} {_fmt(tip)} {v}"


def item_to_label_text(
    item: ExportItem, *, filters: ExportFilters, task: str, masks: dict[str, np.ndarray] | None = None
) -> str:
    """The whole label file of one image (``""`` for a background image); ``masks`` by tool if decoded."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    convert = record_to_seg_row if task == "segment" else record_to_pose_row
    masks = masks or {}
    rows = [convert(r, class_id=filters.class_id(r.tool), mask=masks.get(r.tool)) for r in item.instances()]
    return "".join(f"{row}\n" for row in rows if row is not None)


# -- row → geometry (what a loader sees) -----------------------------------------------------
def _split_row(row: str) -> tuple[int, np.ndarray]:
    parts = row.split()
    if len(parts) < 5:
        raise ValueError(f"a YOLO row needs a class and at least 4 numbers, got {row[:80]!r}; {_REEXPORT}")
    try:
        values = np.array([float(v) for v in parts[1:]], dtype=np.float64)
        class_id = int(parts[0])
    except ValueError:
        raise ValueError(f"a YOLO row holds a value that is not a number ({row[:80]!r}); {_REEXPORT}") from None
    if not np.all(np.isfinite(values)):
        raise ValueError(f"a YOLO row holds a non-finite coordinate ({row[:80]!r}); {_REEXPORT}")
    return class_id, values


def seg_row_to_polygon(row: str, size_wh: tuple[int, int]) -> tuple[int, np.ndarray]:
    """``(class_id, (N, 2) pixel xy)``: the row's polygon as ultralytics scales it."""
    class_id, values = _split_row(row)
    if len(values) < 6 or len(values) % 2:
        raise ValueError(f"a YOLO-seg row needs at least 3 x y pairs, got {len(values)} numbers; {_REEXPORT}")
    return class_id, denormalise_xy(values, size_wh)


def seg_row_to_mask(row: str, size_hw: tuple[int, int]) -> tuple[int, np.ndarray]:
    """``(class_id, (H, W) bool mask)`` rasterised the way ultralytics does when training."""
    h, w = size_hw
    class_id, xy = seg_row_to_polygon(row, (w, h))
    return class_id, polygon_to_mask(xy, size_hw)


def pose_row_to_box_tip(
    row: str, size_wh: tuple[int, int]
) -> tuple[int, tuple[float, float, float, float], tuple[float, float] | None, int]:
    """``(class_id, box xyxy px, tip xy px or None, visibility)`` of a YOLO-pose row."""
    class_id, values = _split_row(row)
    if len(values) != 7:
        raise ValueError(f"a YOLO-pose row with one keypoint has 8 fields, got {len(values) + 1}; {_REEXPORT}")
    w, h = size_wh
    cx, cy, bw, bh, tx, ty, v = values
    box = ((cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h)
    tip = (tx * w, ty * h) if v > 0 else None
    return class_id, box, tip, int(v)


def data_yaml_text(*, class_names: list[str], splits: list[str], task: str) -> str:
    """``data.yaml`` for ultralytics; paths relative to the file's folder (no absolute path)."""
    lines = [
        f"# labeltool export for ultralytics YOLO ({task}); paths are relative to this file.",
        f"# Train with e.g.: yolo train model=yolo11n-{'seg' if task == 'segment' else 'pose'}.yaml data=<this file>"
        + (" fliplr=0" if len(class_names) > 1 else ""),
    ]
    train = "train" if "train" in splits else splits[0]
    val = "val" if "val" in splits else train
    if train != "train" or val != "val":
        lines.append(f"# this export has only the {', '.join(splits)} split(s): train and val share images")
    lines += [f"train: images/{train}", f"val: images/{val}"]
    if "test" in splits:
        lines.append("test: images/test")
    lines.append(f"nc: {len(class_names)}")
    lines.append("names:")
    lines += [f"  {i}: {name}" for i, name in enumerate(class_names)]
    if task == "pose":
        lines += ["kpt_shape: [1, 3]  # one keypoint (the tooltip): x, y, visibility", "flip_idx: [0]"]
    return "\n".join(lines) + "\n"
