"""The click group every command shares: user errors and storage faults as one line, the store
opened only when a command needs it, every area's commands registered."""

from __future__ import annotations

import sqlite3

import click
import pytest
from click.testing import CliRunner
from sqlalchemy.exc import OperationalError

from labeltool.cli import cli
from labeltool.commands.base import LabeltoolGroup, StoreRef
from labeltool.store import StoreError


def _sqlite_full() -> OperationalError:
    con = sqlite3.connect(":memory:", isolation_level=None)
    con.execute("CREATE TABLE t (x)")
    con.execute("PRAGMA max_page_count = 2")
    try:
        con.execute("INSERT INTO t VALUES (zeroblob(9000))")
    except sqlite3.Error as exc:
        return OperationalError("INSERT INTO t ...", {}, exc)
    finally:
        con.close()
    raise AssertionError("SQLite did not refuse the write")


@click.group(cls=LabeltoolGroup)
def group() -> None:
    """A group like labeltool's, with commands that fail in each way."""


@group.command("store-error")
def _store_error() -> None:
    raise StoreError("the video is not in the store; see `labeltool status` for names")


@group.command("permission")
def _permission() -> None:
    raise PermissionError("/exports/x: permission denied")


@group.command("disk-full")
def _disk_full() -> None:
    raise _sqlite_full()


@group.command("bug")
def _bug() -> None:
    raise OperationalError("SELECT * FROM missing", {}, sqlite3.OperationalError("no such table: missing"))


@pytest.mark.parametrize(
    "command, line",
    [
        # a user error the library raises: one line, exit 1
        ("store-error", "Error: the video is not in the store; see `labeltool status` for names"),
        # a file system refusal
        ("permission", "Error: /exports/x: permission denied"),
        # a full disk, read from SQLite's own error code: the problem and the fix
        ("disk-full", "Error: the database refused a write: the disk holding the database is full (database or "
                      "disk is full): free space on the database's disk (or ask an admin to), then run the command again"),
    ],
)
def test_user_errors_and_storage_faults_print_one_line(command, line):
    r = CliRunner().invoke(group, [command])
    assert r.exit_code == 1 and r.output.strip() == line, r.output


def test_a_database_error_that_is_not_a_storage_fault_is_not_hidden():
    r = CliRunner().invoke(group, ["bug"])
    assert r.exit_code == 1 and isinstance(r.exception, OperationalError)  # re-raised as it is: a bug


def test_the_store_is_opened_on_first_use_only(tmp_path):
    ref = StoreRef(f"sqlite:///{tmp_path / 'missing' / 'x.db'}")  # nothing opened yet: no error
    with pytest.raises(StoreError, match="does not exist; create it first"):
        ref.get()
    ok = StoreRef(f"sqlite:///{tmp_path / 'x.db'}")
    assert ok.get() is ok.get()
    ok.get().close()
    r = CliRunner().invoke(cli, ["--db", f"sqlite:///{tmp_path / 'missing' / 'x.db'}", "synth", "--help"])
    assert r.exit_code == 0, r.output  # a command that needs no store never opens it


def test_every_area_registers_its_commands():
    assert {"synth", "ingest", "status", "db", "users", "propose", "sample", "assign", "progress", "serve",
            "export", "evaluate"} <= set(cli.commands)
