"""`labeltool evaluate`: 3D tooltip tracking against the kinematics."""

from __future__ import annotations

from pathlib import Path

import click

from labeltool.commands.base import StoreRef, cli, pass_store


@cli.command()
@click.option("--out", "out_dir", type=click.Path(path_type=Path), required=True, help="Report folder.")
@click.option("--labels", "labels", multiple=True, default=("accepted",), show_default=True,
              metavar="accepted|run:ID|gt", help="Label source; repeat to compare sources in one table.")
@click.option("--depth", default="depth-anything", show_default=True,
              type=click.Choice(["depth-anything", "metric3d", "gt", "gt-tip"]), help="Depth backend.")
@click.option("--depth-model", default=None, metavar="ID_OR_DIR",
              help="depth-anything: HF id or save_pretrained dir; metric3d: REPO_OR_DIR[:ENTRY].")
@click.option("--camera", default="paper", show_default=True, type=click.Choice(["paper", "pinhole"]),
              help="paper: Xc=[u,v,depth]; pinhole: back-project with intrinsics and metric depth.")
@click.option("--fit-frames", default=1000, show_default=True, help="Frames per tool for the R|t fit.")
@click.option("--fit-scope", default="dataset", show_default=True, type=click.Choice(["dataset", "video"]),
              help="One fit per tool over all videos (paper) or per video.")
@click.option("--seed", default=0, show_default=True, help="Seed of the fit-frame sample.")
@click.option("--scaling", default="none", show_default=True, type=click.Choice(["none", "median"]),
              help="TAPVid-3D scaling of predictions before AJ/APD.")
@click.option("--tip-depth", default="mask-nearest", show_default=True,
              type=click.Choice(["mask-nearest", "pixel"]), help="How depth is read at a tip.")
@click.option("--gt-dir", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="Synthetic dataset folder (ground truth for --labels gt, --depth gt, visibility).")
@click.option("--intrinsics", default=None, metavar="FX,FY,CX,CY", help="Pinhole intrinsics, stored-frame pixels.")
@click.option("--videos", "videos", default=None, metavar="A,B", help="Only these videos.")
@click.option("--split", default=None, help="Only videos of this split (train, val, test).")
@click.option("--recompute-depth", is_flag=True, help="Ignore and replace cached depth maps.")
@click.option("--device", default=None, help="torch device for depth models (default: cuda if available).")
@click.option("--batch-size", default=None, type=int, help="Frames per depth-model batch.")
@click.option("--no-plots", is_flag=True, help="Skip the trajectory PNGs.")
@click.option("--include-difficult", is_flag=True, help="Score frames flagged difficult too (left out by default).")
@pass_store
def evaluate(ref: StoreRef, out_dir: Path, labels: tuple[str, ...], videos: str | None, no_plots: bool, **kw) -> None:
    """Score 3D tooltip tracks (labels + depth + R|t fit) against the kinematics."""
    from labeltool.track3d.errors import EvaluationError
    from labeltool.track3d.evaluate import EvalOptions, evaluate as run_evaluation
    from labeltool.track3d.report import evaluation_to_table, save_report

    if out_dir.exists() and not out_dir.is_dir():
        raise click.ClickException(f"--out {out_dir} is a file; pass a folder for the report")
    names = [n.strip() for n in videos.split(",") if n.strip()] if videos else None
    opts = EvalOptions(labels=list(labels), videos=names, progress=True, **kw)
    try:
        ev = run_evaluation(ref.get(), opts)
        written = save_report(ev, out_dir, plots=not no_plots, progress=True)
    except (EvaluationError, FileExistsError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(evaluation_to_table(ev).split("\n## Per video")[0].rstrip())
    click.echo(f"wrote {len(written)} files to {out_dir}")
