"""``labeltool export``: selection → label files → fidelity check → images → manifest, atomically.

Order matters: the labels are selected, converted and read back *before* anything is
written, so a fidelity failure or a bad filter leaves no trace; then images, labels and the
manifest go into a temporary folder that is renamed to ``OUT`` (see :mod:`.writer`). The
whole export reads one consistent snapshot of the store (one read transaction).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from labeltool.export import coco, yolo
from labeltool.export.fidelity import FidelityReport, coco_fidelity, decode_instances, yolo_fidelity
from labeltool.export.manifest import build_manifest, save_manifest, sha256_bytes
from labeltool.export.selection import ExportError, ExportFilters, ExportSelection
from labeltool.export.service import select_for_export
from labeltool.export.writer import atomic_dir, check_out_path
from labeltool.store import Store
from labeltool.store.videos import frame_jpeg

FORMATS = {"yolo": "segment", "yolo-pose": "pose", "coco": "coco"}
DEFAULT_MIN_IOU = 0.9


@dataclass(frozen=True)
class ExportOptions:
    min_iou: float = DEFAULT_MIN_IOU
    force: bool = False
    overwrite: bool = False
    images: bool = True
    progress: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_iou <= 1.0:
            raise ExportError(f"--min-iou must lie in [0, 1], got {self.min_iou}; the default is {DEFAULT_MIN_IOU}")


@dataclass
class ExportResult:
    out: Path
    fmt: str
    manifest: dict[str, Any]
    fidelity: FidelityReport
    warnings: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        c = self.manifest["counts"]
        splits = ", ".join(f"{s} {v['images']} images/{v['instances']} instances" for s, v in c["per_split"].items())
        out = [
            f"exported {c['images']} images, {c['instances']} instances from {c['videos']} videos "
            f"as {self.fmt} to {self.out} ({splits})",
            self.fidelity.summary(),
        ]
        skipped = ", ".join(f"{k} {v}" for k, v in c["skipped"].items())
        if skipped:
            out.append(f"skipped: {skipped}")
        left = ", ".join(f"{k} {v}" for k, v in c["labels_not_exported"].items())
        if left:
            out.append(f"lane-0 labels not exported (by status): {left}")
        out += [f"warning: {w}" for w in self.warnings]
        return out


def _label_contents(
    selection: ExportSelection, fmt: str, *, min_iou: float, progress: bool
) -> tuple[dict[str, bytes], FidelityReport]:
    """Label files ``{relative path: bytes}`` and their read-back fidelity (nothing written)."""
    filters = selection.filters
    files: dict[str, bytes] = {}
    if fmt == "coco":
        report = FidelityReport(measure="COCO RLE decoded vs stored mask (exact)", threshold=min_iou)
        for split in selection.splits():
            items = selection.items_in(split)
            payload = coco.coco_to_json_bytes(coco.items_to_coco(items, filters=filters))
            report.instances += coco_fidelity(payload, items, split=split)
            files[f"annotations/instances_{split}.json"] = payload
        return files, report
    task = FORMATS[fmt]
    measure = "YOLO-seg row rasterised as ultralytics does vs stored mask" if task == "segment" else (
        "YOLO-pose box vs mask box"
    )
    report = FidelityReport(measure=measure, threshold=min_iou)
    for item in tqdm(selection.items, desc=f"{fmt} labels", unit="image", disable=not progress):
        masks = decode_instances(item)  # once per instance, in its box: conversion and read-back share it
        text = yolo.item_to_label_text(item, filters=filters, task=task, crops=masks)
        report.instances += yolo_fidelity(item, text, task=task, masks=masks)
        files[f"labels/{item.split}/{item.stem}.txt"] = text.encode("utf-8")
    data_yaml = yolo.data_yaml_text(class_names=filters.class_names, splits=selection.splits(), task=task)
    files["data.yaml"] = data_yaml.encode("utf-8")
    return files, report


def _warnings(selection: ExportSelection, fmt: str, images: bool) -> list[str]:
    out = []
    splits = selection.splits()
    if "val" not in splits:
        out.append(f"no val split in this export (only {', '.join(splits)}); assign splits with `labeltool sample`")
    if "train" not in splits:
        out.append(f"no train split in this export (only {', '.join(splits)})")
    if not images:
        out.append("images were not written (--no-images); training needs them")
    if fmt != "coco" and not selection.filters.single_class:
        out.append("left/right classes: train with fliplr=0 so a horizontal flip does not swap the tools")
    return out


def export_dataset(
    store: Store, out: Path | str, *, fmt: str, filters: ExportFilters | None = None,
    options: ExportOptions | None = None,
) -> ExportResult:
    """Export lane-0 labels of ``store`` as ``fmt`` (``yolo``, ``yolo-pose`` or ``coco``) into ``out``."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    filters = filters or ExportFilters()
    options = options or ExportOptions()
    final = check_out_path(out, overwrite=options.overwrite)  # fail before reading anything
    with store.session() as session:
        selection = select_for_export(session, filters)
        label_files, report = _label_contents(selection, fmt, min_iou=options.min_iou, progress=options.progress)
        if not report.ok and not options.force:
            raise ExportError(report.failure_message())
        warnings = _warnings(selection, fmt, options.images)
        if not report.ok:
            warnings.append(f"--force: {len(report.below())} instance(s) below IoU {options.min_iou:g} exported")
        hashes: dict[str, str] = {}
        with atomic_dir(out, overwrite=options.overwrite) as tmp:
            if options.images:
                for item in tqdm(selection.items, desc="images", unit="image", disable=not options.progress):
                    rel = f"images/{item.split}/{item.stem}.jpg"
                    jpeg = frame_jpeg(session, item.frame_id)
                    path = tmp / rel
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_bytes(jpeg)
                    hashes[rel] = sha256_bytes(jpeg)
            for rel in sorted(label_files):
                path = tmp / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(label_files[rel])
                hashes[rel] = sha256_bytes(label_files[rel])
            manifest = build_manifest(
                fmt=fmt, selection=selection, store_url=store.url, fidelity=report.to_dict(),
                file_hashes=hashes, label_files=sorted(label_files), images_written=options.images,
                warnings=warnings, tips_outside_mask=sum(i.tip_in_mask is False for i in report.instances),
            )
            save_manifest(tmp, manifest)
    return ExportResult(out=final, fmt=fmt, manifest=manifest, fidelity=report, warnings=warnings)
