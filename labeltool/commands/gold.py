"""`labeltool gold add|remove|list`: the frames residents are scored against (see labeltool.curate.gold)."""

from __future__ import annotations

import json

import click

from labeltool.commands.base import StoreRef, cli, pass_store


def parse_share(text: str) -> float:
    """``"10%"`` or ``"0.1"`` → 0.1 (raises ``click.BadParameter`` naming the form)."""
    raw = str(text).strip()
    try:
        value = float(raw[:-1]) / 100.0 if raw.endswith("%") else float(raw)
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a share of frames; write e.g. 10% or 0.1") from None
    return value


@cli.group()
def gold() -> None:
    """Gold frames: frames whose lane-0 labels are the reference residents are scored against."""


@gold.command("add")
@click.option("--video", required=True, help="Video name, e.g. Suturing_B001.")
@click.option("--frames", required=True, metavar="3,5,10-12", help="Frame indices and ranges.")
@click.option("--by", "added_by", default=None, help="Who marks them (recorded with the frames).")
@pass_store
def gold_add(ref: StoreRef, video: str, frames: str, added_by: str | None) -> None:
    """Mark frames gold; each must have accepted (or absent) lane-0 labels for both tools."""
    from labeltool.curate.gold import mark_gold, parse_frames

    try:
        indices = parse_frames(frames)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--frames") from None
    new = mark_gold(ref.get(), video, indices, added_by=added_by)
    old = sorted(set(indices) - set(new))
    click.echo(f"{video}: {len(new)} frame{'s' if len(new) != 1 else ''} marked gold"
               + (f" ({', '.join(map(str, new))})" if new else "")
               + (f"; already gold: {', '.join(map(str, old))}" if old else ""))


@gold.command("remove")
@click.option("--video", required=True, help="Video name.")
@click.option("--frames", required=True, metavar="3,5,10-12", help="Frame indices and ranges.")
@pass_store
def gold_remove(ref: StoreRef, video: str, frames: str) -> None:
    """Unmark gold frames (residents' gold-lane labels stay stored, they are no longer scored)."""
    from labeltool.curate.gold import parse_frames, unmark_gold

    try:
        indices = parse_frames(frames)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--frames") from None
    click.echo(f"{video}: {unmark_gold(ref.get(), video, indices)} frame(s) no longer gold")


@gold.command("list")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@pass_store
def gold_list(ref: StoreRef, as_json: bool) -> None:
    """The gold frames, and each resident's scores against them."""
    from labeltool.curate.gold import listing
    from labeltool.review.gold import gold_report

    store = ref.get()
    frames = listing(store)
    report = gold_report(store)
    if as_json:
        click.echo(json.dumps({"frames": frames, "by_resident": report["by_resident"], "wrong": report["wrong"]},
                              indent=2))
        return
    for f in frames:
        click.echo(f"{f['video']}  frame {f['frame']}  ({f['source']}, by {f['added_by'] or '-'})")
    click.echo(f"{len(frames)} gold frame(s)")
    for r in report["by_resident"]:
        click.echo(f"{r['resident']}: {r['n']} labels, mean IoU {r['mean_iou']}, mean tip error "
                   f"{r['mean_tip_px'] if r['mean_tip_px'] is not None else '-'} px, {r['wrong']} wrong")
