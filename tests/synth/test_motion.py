"""Motion style follows skill: novices are jerkier, slower and leave the view more often."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.synth.camera import sample_camera
from labeltool.synth.scene import sample_pad, sample_ports
from labeltool.synth.skill import PROFILES, SURGEON_SKILL, sample_grs, skill_of
from labeltool.synth.trajectory import exit_targets, sample_motion

SEEDS = range(12)


def _motions(level: str):
    """Twelve 6-second motions at 30 fps (one sample per frame) for one skill level."""
    out = []
    for seed in SEEDS:
        rng = np.random.default_rng([seed, 99])
        camera = sample_camera(rng, rng, (640, 480))
        pad = sample_pad(rng)
        ports = sample_ports(rng, pad)
        motion, _ = sample_motion(rng, PROFILES[level], pad, ports, exit_targets(camera, pad, ports),
                                  n_frames=180, fps=30.0, sub=1, lead=0)
        out.append((camera, motion))
    return out


@pytest.fixture(scope="module")
def by_skill():
    return {level: _motions(level) for level in "NIE"}


def _mean_abs_jerk(tip_xyz: np.ndarray, fps: float = 30.0) -> float:
    jerk = np.diff(tip_xyz, n=3, axis=0) * fps**3
    return float(np.linalg.norm(jerk, axis=-1).mean())


def test_novices_are_measurably_jerkier_than_experts(by_skill):
    jerk = {lvl: np.median([_mean_abs_jerk(m.tip_xyz) for _, m in by_skill[lvl]]) for lvl in "NIE"}
    assert jerk["N"] > 2.0 * jerk["E"]
    assert jerk["N"] > jerk["I"] > jerk["E"]


def test_novices_leave_the_view_more_often(by_skill):
    def out_fraction(level):
        fractions = []
        for camera, m in by_skill[level]:
            uv = camera.project(m.tip_xyz)
            inside = (uv[..., 0] >= 0) & (uv[..., 0] < 640) & (uv[..., 1] >= 0) & (uv[..., 1] < 480)
            fractions.append(1.0 - inside.mean())
        return float(np.mean(fractions))

    assert out_fraction("N") > out_fraction("E")
    assert out_fraction("N") < 0.25  # tools are out of view only for a few % of the frames


def test_experts_get_further_through_the_task(by_skill):
    def passes(level):
        return np.mean([int((np.diff(m.passes.astype(int)) != 0).sum()) for _, m in by_skill[level]])

    assert passes("E") > passes("N")


def test_motion_is_continuous_and_above_the_pad(by_skill):
    for _, m in by_skill["N"]:
        step = np.linalg.norm(np.diff(m.tip_xyz, axis=0), axis=-1)
        assert step.max() < 0.02  # no teleporting: < 2 cm per frame
        assert np.all(m.grip_rad >= 0) and np.all(m.grip_rad < 1.0)
        rot = m.rot
        assert np.allclose(rot @ np.swapaxes(rot, -1, -2), np.eye(3), atol=1e-9)


@pytest.mark.parametrize(("surgeon", "skill"), sorted(SURGEON_SKILL.items()))
def test_surgeon_skill_table_matches_jigsaws(surgeon, skill):
    expected = {"B": "N", "C": "I", "D": "E", "E": "E", "F": "I", "G": "N", "H": "N", "I": "N"}
    assert skill_of(surgeon) == skill == expected[surgeon]


def test_grs_items_are_in_range_and_track_skill():
    rng = np.random.default_rng(0)
    totals = {lvl: [sum(sample_grs(rng, lvl)) for _ in range(200)] for lvl in "NIE"}
    for values in totals.values():
        assert 6 <= min(values) and max(values) <= 30
    assert np.mean(totals["N"]) < np.mean(totals["I"]) < np.mean(totals["E"])


def test_unknown_surgeon_is_a_clear_error():
    with pytest.raises(ValueError, match="JIGSAWS surgeons are B"):
        skill_of("Z")
