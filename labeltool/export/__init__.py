"""Exports for training and evaluation: YOLO-seg, YOLO-pose and COCO, checked by read-back.

``export_dataset(store, out, fmt="yolo" | "yolo-pose" | "coco", filters=..., options=...)``
selects curated lane-0 labels (split by video), converts them, reads every instance back as
its consumer would, and writes images, labels and a manifest atomically into ``out``.
"""

from labeltool.export.fidelity import FidelityReport
from labeltool.export.pipeline import DEFAULT_MIN_IOU, FORMATS, ExportOptions, ExportResult, export_dataset
from labeltool.export.selection import ExportError, ExportFilters

__all__ = [
    "DEFAULT_MIN_IOU",
    "FORMATS",
    "ExportError",
    "ExportFilters",
    "ExportOptions",
    "ExportResult",
    "FidelityReport",
    "export_dataset",
]
