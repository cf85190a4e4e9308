"""Scene presets: the same trajectories under every look, fields of view honoured by the ground
truth, mixed datasets, jaw shapes, clear errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.synth import SCENES, generate_dataset, load_ground_truth
from labeltool.synth.scene import PART_NAMES, TOOL_SHAPES
from labeltool.synth.surround import fov_mask

SEED = 5
TRIAL = "Suturing_B001"


def _first_frame(root, trial=TRIAL):
    cap = cv2.VideoCapture(str(root / "Suturing" / "video" / f"{trial}_capture1.avi"))
    ok, frame = cap.read()
    cap.release()
    assert ok
    return frame


@pytest.fixture(scope="module")
def per_scene(tmp_path_factory):
    """One 0.3-second trial of the same seed under every preset."""
    out = {}
    for scene in SCENES:
        root = tmp_path_factory.mktemp(f"scene_{scene}")
        generate_dataset(root, n_videos=1, seed=SEED, duration_s=0.3, scene=scene, workers=1)
        out[scene] = root
    return out


def test_every_preset_renders_the_same_motion_and_camera(per_scene):
    truths = {s: load_ground_truth(root, TRIAL) for s, root in per_scene.items()}
    ref = truths["jigsaws"]
    kin = (per_scene["jigsaws"] / "Suturing/kinematics/AllGestures" / f"{TRIAL}.txt").read_bytes()
    for scene, gt in truths.items():
        assert gt.scene == scene
        assert np.array_equal(gt.tip_xy, ref.tip_xy) and np.array_equal(gt.grip_rad, ref.grip_rad), scene
        assert gt.camera.to_json() == ref.camera.to_json(), scene
        assert (per_scene[scene] / "Suturing/kinematics/AllGestures" / f"{TRIAL}.txt").read_bytes() == kin
    frames = {s: _first_frame(root).astype(np.int16) for s, root in per_scene.items()}
    for a in SCENES:
        for b in SCENES:
            if a < b:  # the looks differ a lot, not by noise
                assert np.abs(frames[a] - frames[b]).mean() > 15, (a, b)


def test_jigsaws_shafts_are_as_dark_as_the_bench(tmp_path):
    """Black shafts (most trials): the tool pixels are mostly as dark as the surround."""
    names = generate_dataset(tmp_path, n_videos=4, seed=SEED, duration_s=0.05, scene="jigsaws")
    black = 0
    for name in names:
        gt = load_ground_truth(tmp_path, name)
        if gt.meta["look"]["shaft"] != "black":
            continue
        black += 1
        lum = cv2.cvtColor(_first_frame(tmp_path, name), cv2.COLOR_BGR2GRAY)
        assert np.median(lum[gt.mask(0, 0) | gt.mask(0, 1)]) < 60, name
    assert black >= 2


@pytest.fixture(scope="module")
def tissue(tmp_path_factory):
    root = tmp_path_factory.mktemp("tissue")
    names = generate_dataset(root, n_videos=4, seed=SEED, duration_s=0.3, scene="tissue")
    return root, names


def test_masks_and_tips_stay_inside_the_field_of_view(tissue):
    root, names = tissue
    kinds = []
    for name in names:
        gt = load_ground_truth(root, name)
        look = gt.meta["look"]
        kinds.append(look["fov"])
        inside = fov_mask(look["fov"], look["fov_size"], np.array(look["fov_centre_px"]), gt.size_wh) >= 0.5
        outside = fov_mask(look["fov"], look["fov_size"], np.array(look["fov_centre_px"]), gt.size_wh) == 0
        frame = _first_frame(root, name)
        assert np.percentile(frame[outside], 99) <= 24 if outside.any() else True  # black bars / outside the circle
        for f in range(gt.n_frames):
            for k in (0, 1):
                assert not np.any(gt.mask(f, k) & ~inside), (name, f, k)
                if gt.visible[f, k]:
                    u, v = np.round(gt.tip_xy[f, k]).astype(int)
                    assert inside[v, u]
    assert {"letterbox", "circle"} & set(kinds), kinds  # this seed draws restricted fields of view


def test_mixed_draws_a_preset_per_video(tmp_path):
    names = generate_dataset(tmp_path, n_videos=8, seed=SEED, duration_s=0.05, scene="mixed")
    scenes = [load_ground_truth(tmp_path, n).scene for n in names]
    assert set(scenes) <= set(SCENES) and len(set(scenes)) >= 3, scenes


def test_jaw_shapes_are_rendered_as_drawn(tissue):
    root, names = tissue
    seen = set()
    for name in names:
        gt = load_ground_truth(root, name)
        for k, shape in enumerate(gt.meta["tool_shapes"]):
            seen.add(shape["kind"])
            caps = gt.capsules_cam[0, k]
            jaw = PART_NAMES.index("jaw_a")
            pivot, tip_end = caps[jaw, :3], caps[jaw + 1, 3:6]
            assert np.linalg.norm(tip_end - pivot) == pytest.approx(TOOL_SHAPES[shape["kind"]].jaw_length_m, abs=1e-9)
            assert caps[jaw + 1, 6] == TOOL_SHAPES[shape["kind"]].jaw_tip_radius_m
    assert seen == set(TOOL_SHAPES), seen


def test_unknown_scene_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="scene must be one of jigsaws, tissue, boxtrainer, pad, mixed"):
        generate_dataset(tmp_path, n_videos=1, scene="operating-room")
    assert not any(tmp_path.iterdir())
    result = CliRunner().invoke(cli, ["synth", str(tmp_path / "x"), "--scene", "operating-room"])
    assert result.exit_code == 2 and "operating-room" in result.output


def test_cli_writes_the_chosen_scene(tmp_path):
    result = CliRunner().invoke(cli, ["synth", str(tmp_path), "--videos", "1", "--duration", "0.05", "--scene", "boxtrainer"])
    assert result.exit_code == 0, result.output
    assert "boxtrainer videos" in result.output
    assert load_ground_truth(tmp_path, TRIAL).scene == "boxtrainer"
