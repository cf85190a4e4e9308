from pathlib import Path

import pytest

from tests.ingest.builders import make_jigsaws


@pytest.fixture
def small_jigsaws(tmp_path: Path) -> Path:
    return make_jigsaws(tmp_path / "data", {"Suturing_B001": 20, "Suturing_C001": 12})
