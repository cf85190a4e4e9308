"""Shared fixtures: real SQLite files in tmp_path, a generated synthetic JIGSAWS dataset."""

from __future__ import annotations

import os

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("YOLO_OFFLINE", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from labeltool.store import Store  # noqa: E402
from tests.db import copy_db  # noqa: E402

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

    path = tmp_path_factory.mktemp("ingested") / "store.db"
    s = Store.open(f"sqlite:///{path}")
    summary = ingest_path(s, synth_dir)
    assert summary.ok, summary.failed
    s.close()
    return path


@pytest.fixture
def ingested_store(ingested_db: Path, tmp_path: Path):
    """A private writable copy of the ingested store."""
    dst = copy_db(ingested_db, tmp_path / "ingested.db")
    s = Store.open(f"sqlite:///{dst}")
    yield s
    s.close()
