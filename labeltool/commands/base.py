"""The ``labeltool`` click group and what every command shares.

User errors (bad input, a store problem, a conflict, a full disk or read-only database)
print one line and exit 1, with no traceback. The database URL comes from ``--db`` or ``LABELTOOL_DB``.
"""

from __future__ import annotations

import click
from sqlalchemy.exc import DBAPIError

from labeltool.ingest.jigsaws import InputError
from labeltool.store import DEFAULT_DB_URL, Store, StoreError
from labeltool.store.faults import storage_fault

USER_ERRORS: tuple[type[BaseException], ...] = (StoreError, InputError, FileNotFoundError, PermissionError)


class LabeltoolGroup(click.Group):
    """Turns the library's user errors into one-line ``Error: ...`` messages."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except USER_ERRORS as exc:
            raise click.ClickException(str(exc)) from None
        except DBAPIError as exc:  # a full disk or a read-only database; anything else is a bug: re-raised
            fault = storage_fault(exc)
            if fault is None:
                raise
            raise click.ClickException(f"the database refused a write: {fault.message('run the command again')}") from None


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
