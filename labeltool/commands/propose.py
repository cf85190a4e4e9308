"""`labeltool propose`: fill the store with pseudo-labels from a proposer, resumably."""

from __future__ import annotations

import click

from labeltool.commands.base import StoreRef, cli, pass_store


@cli.command()
@click.option("--proposer", "name", default="classical", show_default=True,
              help="classical (no weights), florence-sam2, yolo, or learned.")
@click.option("--video", "videos", multiple=True, metavar="NAME", help="Only these videos (repeatable).")
@click.option("--device", default=None, help="auto, cpu or cuda (model proposers).")
@click.option("--florence", default=None, metavar="ID_OR_DIR", help="Florence-2 model id or local folder.")
@click.option("--sam2", default=None, metavar="ID_OR_DIR", help="SAM 2 model id or local folder.")
@click.option("--prompt", default=None, help="Florence-2 text prompt.")
@click.option("--batch-size", type=click.IntRange(1, 256), default=None)
@click.option("--video-mode", is_flag=True, default=None,
              help="florence-sam2: Florence-2 on keyframes only, SAM 2 video propagation in between.")
@click.option("--keyframe-every", type=click.IntRange(1), default=None, metavar="K",
              help="florence-sam2 video mode: a Florence-2 keyframe every K frames (default 8).")
@click.option("--half/--no-half", default=None, help="Half precision (default: on with CUDA, off on CPU).")
@click.option("--weights", default=None, metavar="PATH", help="YOLO-seg .pt file (yolo proposer).")
@click.option("--model", default=None, metavar="ID_OR_NAME",
              help="learned, yolo: a model registered by `labeltool train` (see `labeltool models list`).")
@click.option("--tip-rule", default=None, help="Tooltip rule (see docs/propose.md).")
@click.option("--new-run", is_flag=True, help="Start a new run instead of continuing an unfinished one.")
@click.option("--max-frames", type=click.IntRange(1), default=None, help="Stop after this many frames.")
@pass_store
def propose(ref: StoreRef, name: str, videos: tuple[str, ...], new_run: bool, max_frames: int | None,
            **options) -> None:
    """Propose masks and tooltips for every frame not yet done by this run."""
    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer

    given = {k: v for k, v in options.items() if v is not None}
    if "model" in given:  # a registered model lives in the store
        given["store"] = ref.get()
    proposer = build_proposer(name, **given)
    summary = run_proposer(ref.get(), proposer, videos=list(videos) or None, new_run=new_run,
                           progress=True, max_frames=max_frames)
    for line in summary.lines():
        click.echo(line)
