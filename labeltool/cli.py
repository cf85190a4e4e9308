"""``labeltool`` command line: thin click commands that parse, call the library, print.

User errors (bad input, a store problem, a conflict) print one line and exit 1, with no
traceback. The database URL comes from ``--db`` or ``LABELTOOL_DB``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from labeltool.ingest.jigsaws import InputError
from labeltool.store import DEFAULT_DB_URL, Store, StoreError

USER_ERRORS: tuple[type[BaseException], ...] = (StoreError, InputError, FileNotFoundError, PermissionError)


class LabeltoolGroup(click.Group):
    """Turns the library's user errors into one-line ``Error: ...`` messages."""

    def invoke(self, ctx: click.Context):  # noqa: ANN201
        try:
            return super().invoke(ctx)
        except USER_ERRORS as exc:
            raise click.ClickException(str(exc)) from None


class StoreRef:
    """Opens the store on first use, so commands that need none stay fast."""

    def __init__(self, url: str) -> None:
        self.url = url
        self._store: Store | None = None

    def get(self) -> Store:
        if self._store is None:
            self._store = Store.open(self.url)
        return self._store


pass_store = click.make_pass_decorator(StoreRef)


@click.group(cls=LabeltoolGroup)
@click.option(
    "--db", "db_url", envvar="LABELTOOL_DB", default=DEFAULT_DB_URL, show_default=True,
    help="Database URL: sqlite:///path.db or postgresql://user@host/db (env LABELTOOL_DB).",
)
@click.version_option(package_name="labeltool")
@click.pass_context
def cli(ctx: click.Context, db_url: str) -> None:
    """Turn monocular surgical videos into curated labels and 3D tooltip tracks."""
    ctx.obj = StoreRef(db_url)


@cli.command()
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--videos", "n_videos", default=4, show_default=True, help="Number of videos.")
@click.option("--seed", default=0, show_default=True)
@click.option("--duration", "duration_s", default=6.0, show_default=True, help="Seconds per video.")
def synth(out: Path, n_videos: int, seed: int, duration_s: float) -> None:
    """Generate a synthetic JIGSAWS-layout dataset with ground truth into OUT."""
    from labeltool.synth import generate_dataset

    if n_videos < 1:
        raise click.BadParameter("must be at least 1", param_hint="--videos")
    trials = generate_dataset(out, n_videos=n_videos, seed=seed, duration_s=duration_s, progress=True)
    click.echo(f"wrote {len(trials)} videos to {out}: {', '.join(trials)}")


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
    from sqlalchemy import select

    from labeltool.store.models import User

    for u in ref.get().read(lambda s: list(s.scalars(select(User).order_by(User.name)))):
        click.echo(f"{u.name:<24} {u.role:<10} {'active' if u.active else 'disabled'}")


def main() -> None:
    cli(prog_name="labeltool")


if __name__ == "__main__":
    main()
