from pathlib import Path

import pytest

from labeltool.store import Store
from tests.export.builders import copy_db, label_store_from_gt


@pytest.fixture(scope="session")
def accepted_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    """The synthetic store with every frame labelled from ground truth and accepted."""
    path = copy_db(ingested_db, tmp_path_factory.mktemp("accepted") / "store.db")
    store = Store.open(f"sqlite:///{path}")
    label_store_from_gt(store, synth_dir)
    store.close()
    return path
