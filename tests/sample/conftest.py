"""A 40-video seeded store (built once per session) and private writable copies of it."""

from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import copy_db
from tests.sample.builders import add_videos, video_specs

N_VIDEOS = 40
SPEC_SEED = 3


@pytest.fixture(scope="session")
def sample_specs():
    return video_specs(N_VIDEOS, seed=SPEC_SEED)


@pytest.fixture(scope="session")
def sample_db(tmp_path_factory: pytest.TempPathFactory, sample_specs) -> Path:
    path = tmp_path_factory.mktemp("sample") / "store.db"
    s = Store.open(f"sqlite:///{path}")
    add_videos(s, sample_specs)
    s.close()
    return path


@pytest.fixture
def sample_store(sample_db: Path, tmp_path: Path):
    s = Store.open(f"sqlite:///{copy_db(sample_db, tmp_path / 'sample.db')}")
    yield s
    s.close()
