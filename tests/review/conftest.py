"""The hand-computed review store, built once per session; private copies per test."""

from pathlib import Path

import pytest

from labeltool.store import Store
from tests.review.builders import build_review_store
from tests.db import copy_db


@pytest.fixture(scope="session")
def review_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("review") / "store.db"
    s = Store.open(f"sqlite:///{path}")
    build_review_store(s)
    s.close()
    return path


@pytest.fixture
def review_store(review_db: Path, tmp_path: Path):
    s = Store.open(f"sqlite:///{copy_db(review_db, tmp_path / 'review.db')}")
    yield s
    s.close()
