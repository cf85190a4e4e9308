"""The JIGSAWS files: folder layout, kinematics, meta file and video."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from labeltool.synth.skill import SURGEON_SKILL

from .conftest import DURATION_S, TRIALS

N_FRAMES = int(round(DURATION_S * 30))


def _kinematics(root, trial):
    return np.loadtxt(root / "Suturing" / "kinematics" / "AllGestures" / f"{trial}.txt", ndmin=2)


def test_layout_is_exactly_jigsaws(small_dataset):
    files = sorted(str(p.relative_to(small_dataset)) for p in small_dataset.rglob("*") if p.is_file())
    expected = {"Suturing/meta_file_Suturing.txt"}
    for t in TRIALS:
        expected |= {f"Suturing/video/{t}_capture1.avi", f"Suturing/kinematics/AllGestures/{t}.txt"}
        expected |= {f"ground_truth/{t}/ground_truth.json", f"ground_truth/{t}/arrays.npz"}
    assert set(files) == expected


def test_kinematics_lines_have_76_jigsaws_formatted_columns(small_dataset):
    text = (small_dataset / "Suturing/kinematics/AllGestures/Suturing_B001.txt").read_text()
    lines = text.splitlines()
    assert lines and all(len(line.split()) == 76 for line in lines)
    assert all(re.fullmatch(r"-?\d\.\d{6}e[+-]\d\d", v) for v in lines[0].split())


@pytest.mark.parametrize("trial", TRIALS)
def test_psm_xyz_columns_are_the_tip_world_positions(small_dataset, truths, trial):
    kin = _kinematics(small_dataset, trial)
    gt = truths[trial]
    rows = min(len(kin), gt.n_frames)
    assert np.array_equal(kin[:rows, 38:41], gt.tip_world_xyz[:rows, 0])  # PSM-L
    assert np.array_equal(kin[:rows, 57:60], gt.tip_world_xyz[:rows, 1])  # PSM-R
    assert np.allclose(kin[:rows, 75], gt.grip_rad[:rows, 1], atol=1e-6)  # PSM-R gripper
    assert np.allclose(kin[:rows, 56], gt.grip_rad[:rows, 0], atol=1e-6)  # PSM-L gripper


def test_only_the_fourth_trial_has_a_kinematics_length_mismatch(small_dataset, truths):
    counts = {t: len(_kinematics(small_dataset, t)) for t in TRIALS}
    for t in TRIALS[:3]:
        assert counts[t] == N_FRAMES
    assert 1 <= abs(counts["Suturing_E001"] - N_FRAMES) <= 3
    assert truths["Suturing_E001"].n_kinematic_rows == counts["Suturing_E001"]


@pytest.mark.parametrize("start", [0, 19, 38, 57])  # MTM-L, MTM-R, PSM-L, PSM-R
def test_each_group_has_rotations_and_finite_difference_velocities(small_dataset, start):
    kin = _kinematics(small_dataset, "Suturing_C001")
    rot = kin[:, start + 3:start + 12].reshape(-1, 3, 3)
    assert np.allclose(rot @ np.swapaxes(rot, 1, 2), np.eye(3), atol=1e-5)
    assert np.allclose(np.linalg.det(rot), 1.0, atol=1e-5)
    vel = np.gradient(kin[:, start:start + 3], 1 / 30, axis=0)
    assert np.allclose(kin[:, start + 12:start + 15], vel, atol=2e-4)


def test_masters_move_about_three_times_more(small_dataset):
    kin = _kinematics(small_dataset, "Suturing_D001")
    for mtm, psm in ((0, 38), (19, 57)):
        ratio = np.linalg.norm(np.diff(kin[:, mtm:mtm + 3], axis=0), axis=1).sum() / \
            np.linalg.norm(np.diff(kin[:, psm:psm + 3], axis=0), axis=1).sum()
        assert ratio == pytest.approx(3.0, rel=1e-3)


def test_meta_file_has_jigsaws_fields(small_dataset):
    text = (small_dataset / "Suturing/meta_file_Suturing.txt").read_text()
    lines = text.splitlines()
    assert len(lines) == len(TRIALS)
    assert all("\t\t" in line for line in lines)
    for line in lines:
        fields = [f for f in line.split("\t") if f]
        assert len(fields) == 9
        trial, skill, total, *items = fields
        assert trial in TRIALS
        assert skill == SURGEON_SKILL[trial[len("Suturing_")]]
        scores = [int(s) for s in items]
        assert all(1 <= s <= 5 for s in scores) and int(total) == sum(scores)


def test_skill_levels_are_spread_and_grs_follows_skill(small_dataset):
    rows = [[f for f in line.split("\t") if f] for line in
            (small_dataset / "Suturing/meta_file_Suturing.txt").read_text().splitlines()]
    grs = {r[1]: [] for r in rows}
    for r in rows:
        grs[r[1]].append(int(r[2]))
    assert set(grs) == {"N", "I", "E"}
    assert max(grs["N"]) < min(grs["E"])


@pytest.mark.parametrize("trial", TRIALS)
def test_video_decodes_to_the_right_frames(small_dataset, trial):
    cap = cv2.VideoCapture(str(small_dataset / "Suturing" / "video" / f"{trial}_capture1.avi"))
    assert cap.isOpened()
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(30.0)
    assert int(cap.get(cv2.CAP_PROP_FOURCC)) == cv2.VideoWriter_fourcc(*"MJPG")
    frames = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        assert frame.shape == (480, 640, 3)
        frames += 1
    cap.release()
    assert frames == N_FRAMES
