"""Fixtures: the labelled synthetic store (built once, copied per test) and an export root.

See :mod:`tests.export.builders` for what the labelled store holds.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import copy_db
from tests.export.builders import label_store_from_gt


@pytest.fixture(scope="session")
def labelled_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    path = copy_db(ingested_db, tmp_path_factory.mktemp("labelled") / "store.db")
    store = Store.open(f"sqlite:///{path}")
    label_store_from_gt(store, synth_dir)
    store.close()
    return path


@pytest.fixture
def labelled_store(labelled_db: Path, tmp_path: Path):
    """A private writable copy of the labelled store."""
    store = Store.open(f"sqlite:///{copy_db(labelled_db, tmp_path / 'labelled.db')}")
    yield store
    store.close()


@pytest.fixture
def out_root(tmp_path: Path) -> Path:
    root = tmp_path / "exports"
    root.mkdir()
    return root
