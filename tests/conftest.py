"""Shared fixtures: real SQLite files in tmp_path, a generated synthetic JIGSAWS dataset, the
populated curation store (curate, UI and reliability tests) and Debian's chromium.

Builders live in helper modules (``tests/db.py``, ``tests/<area>/builders.py``), never in test
modules or conftests, so any test may import them.
"""

from __future__ import annotations

import os

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("YOLO_OFFLINE", "1")

from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import built_db, private_store

SYNTH_SEED = 11  # a seed no proposer was tuned on


@pytest.fixture
def db_url(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'store.db'}"


@pytest.fixture(scope="session")
def pg_server():
    """A private PostgreSQL server for the session (see tests/pg.py)."""
    from tests.pg import PostgresServer

    server = PostgresServer()
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def any_db_url(request, tmp_path: Path) -> str:
    """The same test on an SQLite file and on a fresh PostgreSQL database."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'store.db'}"
    return request.getfixturevalue("pg_server").new_database()


@pytest.fixture
def any_store(any_db_url: str):
    s = Store.open(any_db_url)
    yield s
    s.close()


@pytest.fixture
def store(db_url: str):
    s = Store.open(db_url)
    yield s
    s.close()


@pytest.fixture(scope="session")
def synth_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three 2-second synthetic JIGSAWS videos with ground truth (generated once), in the
    original pink-pad look (``scene="pad"``) that the workflow tests were written against."""
    from labeltool.synth import generate_dataset

    out = tmp_path_factory.mktemp("synth")
    generate_dataset(out, n_videos=3, seed=SYNTH_SEED, duration_s=2.0, scene="pad")
    return out


@pytest.fixture(scope="session")
def ingested_db(tmp_path_factory: pytest.TempPathFactory, synth_dir: Path) -> Path:
    """A store file with the synthetic dataset ingested; copy it before writing to it."""
    from labeltool.ingest import ingest_path

    def ingest(store: Store) -> None:
        summary = ingest_path(store, synth_dir)
        assert summary.ok, summary.failed

    return built_db(tmp_path_factory.mktemp("ingested") / "store.db", ingest)


@pytest.fixture
def ingested_store(ingested_db: Path, tmp_path: Path):
    """A private writable copy of the ingested store."""
    yield from private_store(ingested_db, tmp_path / "ingested.db")


@pytest.fixture(scope="session")
def ui_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    """The ingested store plus :func:`tests.curate.builders.populate` (built once; tests copy it)."""
    from tests.curate.builders import populate

    return built_db(tmp_path_factory.mktemp("ui") / "ui.db", lambda s: populate(s, synth_dir), source=ingested_db)


@pytest.fixture
def ui_store(ui_db: Path, tmp_path: Path):
    """A private writable copy of the populated curation store."""
    yield from private_store(ui_db, tmp_path / "ui.db")


@pytest.fixture
def users(ui_store: Store) -> dict:
    """``name -> SessionUser`` for the curation store's users."""
    from labeltool.curate.users import SessionUser
    from labeltool.store.users import list_users

    return {u.name: SessionUser(id=u.id, name=u.name, role=u.role) for u in ui_store.read(list_users)}


@pytest.fixture
def videos(ui_store: Store) -> dict:
    """``video name -> id``."""
    from labeltool.store.videos import list_videos

    return {v.name: v.id for v in ui_store.read(list_videos)}


@pytest.fixture(scope="module")
def browser():
    """Debian's chromium through Playwright (one per test module)."""
    from playwright.sync_api import sync_playwright

    from tests.ui.browser import launch

    with sync_playwright() as pw:
        b = launch(pw)
        yield b
        b.close()
