"""Fixtures: the labelled synthetic store (built once, copied per test) and an export root.

See :mod:`tests.export.builders` for what the labelled store holds.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.db import built_db, private_store
from tests.export.builders import label_store_from_gt


@pytest.fixture(scope="session")
def labelled_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    return built_db(tmp_path_factory.mktemp("labelled") / "store.db", lambda s: label_store_from_gt(s, synth_dir),
                    source=ingested_db)


@pytest.fixture
def labelled_store(labelled_db: Path, tmp_path: Path):
    """A private writable copy of the labelled store."""
    yield from private_store(labelled_db, tmp_path / "labelled.db")


@pytest.fixture
def out_root(tmp_path: Path) -> Path:
    root = tmp_path / "exports"
    root.mkdir()
    return root
