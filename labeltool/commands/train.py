"""`labeltool train` and `labeltool models`: proposer models learned from the curated labels."""

from __future__ import annotations

import json

import click

from labeltool.commands.base import StoreRef, cli, pass_store


def _names(text: str | None) -> tuple[str, ...]:
    return tuple(n.strip() for n in (text or "").split(",") if n.strip())


@cli.command()
@click.option("--kind", type=click.Choice(["learned", "yolo"]), default="learned", show_default=True,
              help="learned: the compact CPU segmenter; yolo: ultralytics YOLO11-seg (optional extra).")
@click.option("--videos", default=None, metavar="A,B", help="Train on these videos (default: every video).")
@click.option("--split", default=None, type=click.Choice(["train", "val", "test"]),
              help="Train on the videos of this split (curated frames of the others are scored as unseen).")
@click.option("--name", default=None, help="Model name (default <kind>-<id>).")
@click.option("--seed", default=0, show_default=True, help="Seed of the held-out split, augmentation and weights.")
@click.option("--val-fraction", default=0.2, show_default=True, help="Share of each video's curated frames held out.")
@click.option("--steps", type=click.IntRange(1), default=None, help="learned: training steps (default 300).")
@click.option("--background/--no-background", default=None,
              help="learned: also read each video's temporal-median background (default off).")
@click.option("--threads", type=click.IntRange(1), default=None, help="learned: torch threads.")
@click.option("--weights", default=None, metavar="PATH", help="yolo: a local pretrained YOLO-seg .pt (else the yaml).")
@click.option("--model-yaml", default="yolo11n-seg.yaml", show_default=True, help="yolo: architecture without --weights.")
@click.option("--epochs", type=click.IntRange(1), default=50, show_default=True, help="yolo: epochs.")
@click.option("--imgsz", type=click.IntRange(32), default=320, show_default=True, help="yolo: image size.")
@click.option("--batch", type=click.IntRange(1), default=8, show_default=True, help="yolo: batch size.")
@click.option("--device", default="auto", show_default=True, help="yolo: auto, cpu or cuda.")
@pass_store
def train(ref: StoreRef, videos: str | None, **options) -> None:
    """Train a proposer model on the curated labels (lane 0, human-finished) and register it."""
    from labeltool.learn.pipeline import TrainOptions, train_model

    opts = TrainOptions(videos=_names(videos), progress=True, **options)
    for line in train_model(ref.get(), opts).lines:
        click.echo(line)


@cli.group()
def models() -> None:
    """Registered proposer models: list, show, remove."""


def _fmt(v) -> str:
    return "-" if v is None else str(v)


@models.command("list")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@pass_store
def models_list(ref: StoreRef, as_json: bool) -> None:
    """Every registered model with what it was trained on and its validation score."""
    from labeltool.store.models_registry import list_models

    rows = ref.get().read(list_models)
    if as_json:
        click.echo(json.dumps([m.to_dict() for m in rows], indent=2))
        return
    if not rows:
        click.echo("no models registered; train one with `labeltool train --kind learned`")
        return
    click.echo(f"{'id':>4}  {'name':<24} {'kind':<8} {'frames':>6} {'videos':>6} {'val IoU':>8} {'tip px':>7}  created")
    for m in rows:
        v = m.validation.get("all", {})
        click.echo(f"{m.id:>4}  {m.name:<24} {m.kind:<8} {m.train_labels.get('frames', 0):>6} "
                   f"{len(m.train_labels.get('videos', [])):>6} {_fmt(v.get('iou_median')):>8} "
                   f"{_fmt(v.get('tip_px_median')):>7}  {m.created_at:%Y-%m-%d %H:%M} {m.created_by or ''}")


@models.command("show")
@click.argument("model")
@pass_store
def models_show(ref: StoreRef, model: str) -> None:
    """Everything recorded about MODEL (id or name), as JSON."""
    from labeltool.store.models_registry import get_model

    click.echo(json.dumps(ref.get().read(lambda s: get_model(s, model)).to_dict(), indent=2))


@models.command("remove")
@click.argument("model")
@pass_store
def models_remove(ref: StoreRef, model: str) -> None:
    """Delete MODEL (id or name); runs that used it keep its id and weights hash."""
    from labeltool.store.models_registry import remove_model

    info = ref.get().write(lambda s: remove_model(s, model))
    click.echo(f"removed model {info.id} {info.name!r} ({info.kind})")
