"""A 40-video seeded store (built once per session) and private writable copies of it."""

from pathlib import Path

import pytest

from tests.db import built_db, private_store
from tests.sample.builders import add_videos, video_specs

N_VIDEOS = 40
SPEC_SEED = 3


@pytest.fixture(scope="session")
def sample_specs():
    return video_specs(N_VIDEOS, seed=SPEC_SEED)


@pytest.fixture(scope="session")
def sample_db(tmp_path_factory: pytest.TempPathFactory, sample_specs) -> Path:
    return built_db(tmp_path_factory.mktemp("sample") / "store.db", lambda s: add_videos(s, sample_specs))


@pytest.fixture
def sample_store(sample_db: Path, tmp_path: Path):
    yield from private_store(sample_db, tmp_path / "sample.db")
