"""The export manifest: what went in, from which state of the store, and content hashes.

``manifest.json`` sits at the top of every export. Everything in it except ``created_at`` is
a function of the store and the filters, so two exports of the same store differ only in
that field. Hashes:

- ``labels_sha256``: the exported label rows as stored (id, version, status, RLE, tip, ...);
- ``label_files_sha256``: the label files written (``labels/``, ``annotations/``,
  ``data.yaml``), identical with and without images;
- ``content_sha256``: every file of the export but the manifest (images included).

Each file hash list is ``<relative path>\\t<sha256>\\n`` lines sorted by path.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from labeltool.export.selection import ExportSelection
from labeltool.export.writer import MANIFEST_MARK, MANIFEST_NAME
from labeltool.record import DIFFICULT, OCCLUDED, LabelRecord, LabelStatus


def labeltool_version() -> str:
    """The installed labeltool version (package metadata, so it works from any directory)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("labeltool")
    except PackageNotFoundError:
        return "unknown"


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def files_sha256(file_hashes: dict[str, str]) -> str:
    """One hash over ``{relative path: sha256}`` (sorted by path)."""
    text = "".join(f"{path}\t{file_hashes[path]}\n" for path in sorted(file_hashes))
    return sha256_bytes(text.encode("utf-8"))


def _label_row(record: LabelRecord) -> dict[str, Any]:
    return {
        "label_id": record.label_id,
        "version": record.version,
        "frame_id": record.frame_id,
        "tool": record.tool,
        "status": record.status.value,
        "counts": record.rle["counts"],
        "size": list(record.size_hw),
        "tip_xy": list(record.tip_xy) if record.tip_xy is not None else None,
        "visible": record.visible,
        "score": record.score,
        "source": record.source,
        "flags": {k: True for k in (DIFFICULT, OCCLUDED) if record.flags.get(k)},
    }


def labels_sha256(records: list[LabelRecord]) -> str:
    rows = sorted((_label_row(r) for r in records), key=lambda d: d["label_id"])
    return sha256_bytes(json.dumps(rows, sort_keys=True, separators=(",", ":")).encode("utf-8"))


def selection_counts(selection: ExportSelection, *, tips_outside_mask: int) -> dict[str, Any]:
    """Images, instances and negatives per split and class, plus what was skipped and why."""
    filters = selection.filters
    per_split: dict[str, Any] = {}
    for split in selection.splits():
        items = selection.items_in(split)
        per_class: Counter = Counter()
        for item in items:
            for record in item.instances():
                per_class[filters.class_names[filters.class_id(record.tool)]] += 1
        per_split[split] = {
            "images": len(items),
            "instances": sum(per_class.values()),
            "per_class": dict(sorted(per_class.items())),
            "background_images": sum(1 for i in items if not i.instances()),
            "videos": sorted({i.video_name for i in items}),
        }
    instances = [r for i in selection.items for r in i.instances()]
    return {
        "images": len(selection.items),
        "instances": len(instances),
        "videos": len({i.video_name for i in selection.items}),
        "per_split": per_split,
        "per_status": dict(sorted(Counter(r.status.value for r in instances).items())),
        "per_source": dict(sorted(Counter(r.source for r in instances).items())),
        "proposed_instances": sum(1 for r in instances if r.status is LabelStatus.PROPOSED),
        "absent_or_empty_tools": sum(
            1 for i in selection.items for r in i.labels.values() if r.status is LabelStatus.ABSENT or r.is_empty
        ),
        "tips_outside_mask": tips_outside_mask,
        "occluded_instances": sum(1 for r in instances if r.occluded),
        "occluded_tools": sum(1 for i in selection.items for r in i.labels.values() if r.occluded),
        "difficult_frames": sum(1 for i in selection.items if i.difficult),
        "instances_without_tip": sum(1 for r in instances if r.tip_xy is None),
        "skipped": dict(sorted(selection.skipped.items())),
        "labels_not_exported": selection.labels_not_exported,
    }


def build_manifest(
    *,
    fmt: str,
    selection: ExportSelection,
    store_url: str,
    fidelity: dict[str, Any],
    file_hashes: dict[str, str],
    label_files: list[str],
    images_written: bool,
    warnings: list[str],
    tips_outside_mask: int,
) -> dict[str, Any]:
    records = selection.labels()
    return {
        MANIFEST_MARK: True,
        "labeltool_version": labeltool_version(),
        "format": fmt,
        "filters": selection.filters.to_dict(),
        "classes": selection.filters.class_names,
        "counts": selection_counts(selection, tips_outside_mask=tips_outside_mask),
        "difficult_frames": sorted(f"{i.split}/{i.stem}" for i in selection.items if i.difficult),
        "store": {
            "url": store_url,
            "max_revision_id": selection.max_revision_id,
            "labels_exported": len(records),
            "labels_sha256": labels_sha256(records),
        },
        "fidelity": fidelity,
        "files": {"label_files": len(label_files), "images": images_written, "total": len(file_hashes)},
        "label_files_sha256": files_sha256({p: file_hashes[p] for p in label_files}),
        "content_sha256": files_sha256(file_hashes),
        "warnings": warnings,
        "created_at": datetime.now(UTC).replace(microsecond=0).isoformat(),
    }


def save_manifest(root: Path, manifest: dict[str, Any]) -> Path:
    path = root / MANIFEST_NAME
    path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def load_manifest(root: Path) -> dict[str, Any]:
    with open(Path(root) / MANIFEST_NAME, encoding="utf-8") as f:
        return json.load(f)
