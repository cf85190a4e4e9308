"""Fixtures for the synthetic-data tests: one small dataset generated once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

SEED = 0  # with this seed the 4th trial (E001) has a kinematics file of a different length
DURATION_S = 1.5
TRIALS = ["Suturing_B001", "Suturing_C001", "Suturing_D001", "Suturing_E001"]


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Four 1.5-second trials (surgeons B, C, D, E: novice, intermediate, two experts)."""
    from labeltool.synth import generate_dataset

    out = tmp_path_factory.mktemp("synth_small")
    names = generate_dataset(out, n_videos=4, seed=SEED, duration_s=DURATION_S)
    assert names == TRIALS
    return out


@pytest.fixture(scope="session")
def truths(small_dataset: Path) -> dict:
    from labeltool.synth import load_ground_truth

    return {t: load_ground_truth(small_dataset, t) for t in TRIALS}
