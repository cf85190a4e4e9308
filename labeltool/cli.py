"""``labeltool`` command line: thin click commands that parse, call the library, print.

The group and the shared pieces live in :mod:`labeltool.commands.base`; the data commands
(``synth``, ``ingest``, ``status``, ``db``, ``users``) are here, the others in
``labeltool/commands/<area>.py``. User errors print one line and exit 1, with no traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from labeltool.commands.base import USER_ERRORS, LabeltoolGroup, StoreRef, cli, pass_store

__all__ = ["USER_ERRORS", "LabeltoolGroup", "StoreRef", "cli", "main", "pass_store"]


@cli.command()
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--videos", "n_videos", default=4, show_default=True, help="Number of videos.")
@click.option("--seed", default=0, show_default=True)
@click.option("--duration", "duration_s", default=6.0, show_default=True, help="Seconds per video.")
@click.option("--scene", default="jigsaws", show_default=True,
              type=click.Choice(["jigsaws", "tissue", "boxtrainer", "pad", "mixed"]),
              help="Look of the videos (docs/synth.md); mixed draws one per video.")
@click.option("--stats", "stats_only", is_flag=True,
              help="Print the frame statistics of the videos in OUT next to real JIGSAWS ranges; generate nothing.")
@click.option("--every", default=3, show_default=True, type=click.IntRange(1), help="--stats: every N-th frame.")
def synth(out: Path, n_videos: int, seed: int, duration_s: float, scene: str, stats_only: bool, every: int) -> None:
    """Generate a synthetic JIGSAWS-layout dataset with ground truth into OUT (or, with
    --stats, measure the frames of the videos in OUT)."""
    if stats_only:
        from labeltool.synth.stats import dataset_stats, stats_lines

        try:
            summary = dataset_stats(out, every=every)
        except (FileNotFoundError, OSError, ValueError) as exc:
            raise click.ClickException(str(exc)) from None
        click.echo("\n".join(stats_lines(summary)))
        return
    from labeltool.synth import generate_dataset

    if n_videos < 1:
        raise click.BadParameter("must be at least 1", param_hint="--videos")
    trials = generate_dataset(out, n_videos=n_videos, seed=seed, duration_s=duration_s, progress=True, scene=scene)
    click.echo(f"wrote {len(trials)} {scene} videos to {out}: {', '.join(trials)}")


@cli.command()
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--size", default="640x480", show_default=True, help="Stored frame size WxH, or 'native'.")
@click.option("--fps", default=15.0, show_default=True, help="Stored frame rate (0 keeps native).")
@pass_store
def ingest(ref: StoreRef, path: Path, size: str, fps: float) -> None:
    """Ingest a JIGSAWS folder (video/, kinematics/, meta file) or a folder of videos."""
    from labeltool.ingest import IngestOptions, ingest_path

    size_wh = None if size == "native" else _parse_size(size)
    summary = ingest_path(ref.get(), path, IngestOptions(size_wh=size_wh, fps=fps or None, progress=True))
    for line in summary.lines():
        click.echo(line, err=line.startswith("error"))
    if not summary.ok:
        sys.exit(1)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"{text!r} is not WxH, e.g. 640x480", param_hint="--size") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise click.BadParameter("width and height must lie in 16..4096", param_hint="--size")
    return w, h


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@pass_store
def status(ref: StoreRef, as_json: bool) -> None:
    """Videos, frames and labels per status."""
    from labeltool.store.videos import status_summary

    summary = ref.get().read(status_summary)
    if as_json:
        click.echo(json.dumps(summary, indent=2))
        return
    click.echo(f"store: {ref.get().url}")
    click.echo(f"videos: {summary['videos']}  frames: {summary['frames']}")
    labels = ", ".join(f"{k} {v}" for k, v in sorted(summary["labels"].items())) or "none"
    click.echo(f"labels: {labels}")
    for v in summary["per_video"]:
        counts = ", ".join(f"{k} {c}" for k, c in sorted(v["labels"].items())) or "no labels"
        click.echo(f"  {v['name']:<24} {v['frames']:>5} frames  skill {v['skill'] or '-'}  split {v['split'] or '-'}  {counts}")


@cli.group()
def db() -> None:
    """Database maintenance."""


@db.command("upgrade")
@click.option("--revision", default="head", show_default=True)
@pass_store
def db_upgrade(ref: StoreRef, revision: str) -> None:
    """Apply migrations up to REVISION (opening a store does this too)."""
    from labeltool.store.db import create_store_engine, current_revision, upgrade

    engine = create_store_engine(ref.url)
    try:
        upgrade(engine, revision)
        click.echo(f"database at revision {current_revision(engine)}")
    finally:
        engine.dispose()


@cli.group()
def users() -> None:
    """Manage users (residents, engineers, leads)."""


@users.command("add")
@click.argument("name")
@click.option("--role", type=click.Choice(["resident", "engineer", "lead"]), required=True)
@click.option("--password-stdin", is_flag=True, help="Read the password from standard input.")
@pass_store
def users_add(ref: StoreRef, name: str, role: str, password_stdin: bool) -> None:
    """Add a user; the password is prompted for (or read from stdin)."""
    from labeltool.store.users import add_user

    if password_stdin or not sys.stdin.isatty():
        password = sys.stdin.readline().rstrip("\r\n")
    else:
        password = click.prompt("Password", hide_input=True, confirmation_prompt=True)
    ref.get().write(lambda s: add_user(s, name, role, password))
    click.echo(f"added {role} {name}")


@users.command("list")
@pass_store
def users_list(ref: StoreRef) -> None:
    """List users and roles."""
    from labeltool.store.users import list_users

    for u in ref.get().read(list_users):
        click.echo(f"{u.name:<24} {u.role:<10} {'active' if u.active else 'disabled'}")


# The other areas' commands register themselves on `cli` when imported.
from labeltool.commands import evaluate, export, gold, propose, review, serve, train  # noqa: E402, F401


def main() -> None:
    cli(prog_name="labeltool")


if __name__ == "__main__":
    main()
