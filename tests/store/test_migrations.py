"""The store opens by migrating; models and migrations agree."""

import multiprocessing as mp
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect

from labeltool.store import Store
from labeltool.store.db import create_store_engine, current_revision
from labeltool.store.models import Base


def test_models_and_migrations_agree(any_store: Store):
    store = any_store
    with store.engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        diff = compare_metadata(ctx, Base.metadata)
    assert diff == [], f"models differ from migrations: {diff}"


def test_open_upgrades_to_head_and_sets_pragmas(store: Store):
    tables = set(inspect(store.engine).get_table_names())
    assert {"videos", "frames", "labels", "revisions", "proposals", "users"} <= tables
    assert current_revision(store.engine) is not None
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() >= 5000


def test_reopening_is_a_no_op(db_url: str):
    a = Store.open(db_url)
    rev = current_revision(a.engine)
    a.close()
    b = Store.open(db_url)
    assert current_revision(b.engine) == rev
    b.close()


def _open_and_add(url: str, name: str) -> None:
    from labeltool.store.users import add_user

    s = Store.open(url)
    s.write(lambda ses: add_user(ses, name, "resident", "password123"))
    s.close()


def test_store_opened_concurrently_by_two_processes(tmp_path: Path):
    url = f"sqlite:///{tmp_path / 'fresh.db'}"  # neither process finds a schema yet
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_open_and_add, args=(url, f"user{i}")) for i in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]
    engine = create_store_engine(url)
    with engine.connect() as conn:
        assert conn.exec_driver_sql("SELECT count(*) FROM users").scalar() == 2
    engine.dispose()
