"""The store opens by migrating; models and migrations agree."""

import json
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


def test_scale_indexes_migration_copies_proposal_flags(any_db_url: str):
    """0004_scale_indexes on a store that already holds proposals: ``flags`` is filled from the payload."""
    from sqlalchemy import text

    from labeltool.store.db import upgrade

    engine = create_store_engine(any_db_url)
    try:
        upgrade(engine, "0003_flags_gold")
        flags = {"iou_prev": 0.93, "tip_jump_px": 4.5, "tool_missing": False}
        with engine.begin() as conn:
            conn.execute(text(
                "INSERT INTO videos (name, source_path, content_hash, native_fps, stored_fps, native_width, "
                "native_height, width, height, native_frame_count, frame_count, ingested_at) VALUES "
                "('v', '/v.avi', 'h', 30, 15, 64, 48, 64, 48, 2, 1, CURRENT_TIMESTAMP)"))
            conn.execute(text("INSERT INTO frames (video_id, \"index\", source_index, timestamp_s) "
                              "SELECT id, 0, 0, 0.0 FROM videos"))
            conn.execute(text(
                "INSERT INTO runs (proposer, model_ids, params, code_version, status, started_at, frames_done) "
                "VALUES ('classical', '{}', '{}', 'x', 'finished', CURRENT_TIMESTAMP, 1)"))
            conn.execute(text(
                "INSERT INTO proposals (run_id, frame_id, tool, payload, area, score, created_at) "
                "SELECT runs.id, frames.id, 'left', :payload, 0, 0.5, CURRENT_TIMESTAMP FROM runs, frames"),
                {"payload": json.dumps({"tool": "left", "flags": flags})})
        upgrade(engine)
        with engine.connect() as conn:
            stored = conn.execute(text("SELECT flags FROM proposals")).scalar_one()
            names = {ix["name"] for ix in inspect(conn).get_indexes("labels")}
        assert (json.loads(stored) if isinstance(stored, str) else stored) == flags
        assert "ix_labels_status_lane_frame" in names and "ix_labels_status" not in names
    finally:
        engine.dispose()
