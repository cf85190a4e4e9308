"""The hand-computed review store, built once per session; private copies per test."""

from pathlib import Path

import pytest

from tests.db import built_db, private_store
from tests.review.builders import build_review_store
from tests.review.effort_builders import build_effort_store


@pytest.fixture(scope="session")
def review_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return built_db(tmp_path_factory.mktemp("review") / "store.db", build_review_store)


@pytest.fixture
def review_store(review_db: Path, tmp_path: Path):
    yield from private_store(review_db, tmp_path / "review.db")


@pytest.fixture(scope="session")
def effort_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return built_db(tmp_path_factory.mktemp("effort") / "store.db", build_effort_store)


@pytest.fixture
def effort_store(effort_db: Path, tmp_path: Path):
    yield from private_store(effort_db, tmp_path / "effort.db")
