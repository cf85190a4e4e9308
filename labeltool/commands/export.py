"""`labeltool export yolo|yolo-pose|coco OUT`: training sets from the curated labels."""

from __future__ import annotations

import json
from pathlib import Path

import click

from labeltool.commands.base import StoreRef, cli, pass_store
from labeltool.record import LabelStatus


def _export_options(fn):  # click decorator
    """Options shared by ``export yolo``, ``export yolo-pose`` and ``export coco``."""
    decorators = [
        click.argument("out", type=click.Path(path_type=Path)),
        click.option("--status", "statuses", multiple=True, show_default=True,
                     default=LabelStatus.values(LabelStatus.EXPORTABLE - {LabelStatus.ABSENT}),
                     type=click.Choice(["accepted", "corrected", "proposed"]),
                     help="Label statuses to export (repeatable; corrected: not yet accepted); "
                          "absent tools are always kept as negatives."),
        click.option("--include-proposed", is_flag=True, help="Add proposed pseudo-labels (tagged with source and score)."),
        click.option("--video", "videos", multiple=True, metavar="NAME[,NAME...]", help="Only these videos (repeatable)."),
        click.option("--split-all", type=click.Choice(["train", "val", "test"]), default=None,
                     help="Put every selected video in this split (when the store has no splits yet)."),
        click.option("--single-class", is_flag=True, help="One class 'tool' instead of left_tool/right_tool."),
        click.option("--allow-partial", is_flag=True, help="Also export frames where only one tool is decided."),
        click.option("--min-iou", default=0.9, show_default=True, type=float,
                     help="Fail if an instance reads back below this IoU against its stored mask."),
        click.option("--force", is_flag=True, help="Export even when instances read back below --min-iou."),
        click.option("--overwrite", is_flag=True, help="Replace a previous labeltool export in OUT."),
        click.option("--no-images", is_flag=True, help="Write labels and manifest only (no JPEG files)."),
        click.option("--json", "as_json", is_flag=True, help="Print the manifest as JSON."),
    ]
    for decorator in reversed(decorators):
        fn = decorator(fn)
    return pass_store(fn)


def _run_export(ref: StoreRef, fmt: str, out: Path, statuses: tuple[str, ...], include_proposed: bool,
                videos: tuple[str, ...], split_all: str | None, single_class: bool, allow_partial: bool,
                min_iou: float, force: bool, overwrite: bool, no_images: bool, as_json: bool) -> None:
    from labeltool.export import ExportFilters, ExportOptions, export_dataset

    filters = ExportFilters(
        statuses=statuses, include_proposed=include_proposed,
        videos=tuple(n.strip() for v in videos for n in v.split(",") if n.strip()),
        split_all=split_all, single_class=single_class, allow_partial=allow_partial,
    )
    options = ExportOptions(min_iou=min_iou, force=force, overwrite=overwrite, images=not no_images,
                            progress=not as_json)
    result = export_dataset(ref.get(), out, fmt=fmt, filters=filters, options=options)
    if as_json:
        click.echo(json.dumps(result.manifest, indent=2, sort_keys=True))
        return
    for line in result.lines():
        click.echo(line, err=line.startswith("warning"))


@cli.group()
def export() -> None:
    """Export curated labels for training: YOLO-seg, YOLO-pose or COCO (split by video)."""


@export.command("yolo")
@_export_options
def export_yolo(ref: StoreRef, **kwargs) -> None:
    """YOLO-seg dataset (ultralytics): one polygon row per tool instance, data.yaml, images."""
    _run_export(ref, "yolo", **kwargs)


@export.command("yolo-pose")
@_export_options
def export_yolo_pose(ref: StoreRef, **kwargs) -> None:
    """YOLO-pose dataset: box and tooltip keypoint per tool instance."""
    _run_export(ref, "yolo-pose", **kwargs)


@export.command("coco")
@_export_options
def export_coco(ref: StoreRef, **kwargs) -> None:
    """COCO instances JSON per split: compressed RLE, pixel areas, tip keypoints."""
    _run_export(ref, "coco", **kwargs)
