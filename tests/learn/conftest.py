"""Fixtures: a store with curated labels (ground truth, accepted) and one trained learned model.

The curated store is the ingested synthetic store (seed 11: three 2-second videos, 30 stored
frames each) with every frame of Suturing_B001 and Suturing_C001 labelled from ground truth
and accepted (tools out of the frame marked absent); Suturing_D001 keeps no labels.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import copy_db
from tests.export.builders import label_store_from_gt
from tests.propose.conftest import _one_torch_thread  # noqa: F401 - autouse: one torch thread per test

CURATED = {"Suturing_B001": "train", "Suturing_C001": "train"}
QUICK_STEPS = 60  # enough to learn something, a few seconds on one core


@pytest.fixture(scope="session")
def curated_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    path = copy_db(ingested_db, tmp_path_factory.mktemp("curated") / "store.db")
    store = Store.open(f"sqlite:///{path}")
    label_store_from_gt(store, synth_dir, videos=CURATED, special=False)
    store.close()
    return path


@pytest.fixture(scope="session")
def trained_db(tmp_path_factory: pytest.TempPathFactory, curated_db: Path) -> Path:
    """The curated store plus a learned model ``quick`` trained on Suturing_B001."""
    from labeltool.learn import TrainOptions, train_model

    path = copy_db(curated_db, tmp_path_factory.mktemp("trained") / "store.db")
    store = Store.open(f"sqlite:///{path}")
    train_model(store, TrainOptions(kind="learned", videos=("Suturing_B001",), name="quick", steps=QUICK_STEPS,
                                    threads=1))
    store.close()
    return path


@pytest.fixture
def curated_store(curated_db: Path, tmp_path: Path):
    store = Store.open(f"sqlite:///{copy_db(curated_db, tmp_path / 'curated.db')}")
    yield store
    store.close()


@pytest.fixture
def trained_store(trained_db: Path, tmp_path: Path):
    store = Store.open(f"sqlite:///{copy_db(trained_db, tmp_path / 'trained.db')}")
    yield store
    store.close()
