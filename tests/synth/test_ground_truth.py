"""The ground-truth sidecar agrees with itself, with the video geometry and with the kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage as ndi

from labeltool.synth import CameraModel, GroundTruth, load_ground_truth

from .conftest import TRIALS


@pytest.mark.parametrize("trial", TRIALS)
def test_shapes_and_facts(truths, trial):
    gt = truths[trial]
    assert isinstance(gt, GroundTruth) and isinstance(gt.camera, CameraModel)
    assert gt.trial == trial and gt.fps == 30.0 and gt.size_wh == (640, 480)
    t = gt.n_frames
    assert gt.tip_xy.shape == (t, 2, 2) and gt.tip_cam_xyz.shape == (t, 2, 3) and gt.tip_world_xyz.shape == (t, 2, 3)
    assert gt.visible.shape == (t, 2) and gt.visible.dtype == bool and gt.present.dtype == bool
    assert gt.surgeon == trial[-4] and gt.skill in "NIE"
    assert gt.mask(0, 0).shape == (480, 640) and gt.mask(0, 0).dtype == bool
    depth = gt.depth(0)
    assert depth.shape == (480, 640) and depth.dtype == np.float32


@pytest.mark.parametrize("trial", TRIALS)
def test_camera_projection_and_robot_frame(truths, trial):
    gt = truths[trial]
    cam = gt.camera
    assert np.allclose(cam.project(gt.tip_cam_xyz), gt.tip_xy, atol=1e-9)
    world = gt.tip_cam_xyz @ cam.R_world_from_cam.T + cam.t_world_from_cam
    assert np.allclose(world, gt.tip_world_xyz, atol=1e-12)
    # A real setup: rotation of tens of degrees, translation around 0.1 m, pad 0.1-0.25 m away.
    angle = np.degrees(np.arccos((np.trace(cam.R_world_from_cam) - 1) / 2))
    assert angle > 20
    assert 0.05 < np.linalg.norm(cam.t_world_from_cam) < 0.3
    assert 600 < cam.fx < 820
    depth = gt.depth(0)
    assert 0.09 < float(depth.min()) and float(depth.max()) < 0.26


@pytest.mark.parametrize("trial", TRIALS)
def test_tips_lie_on_their_masks_and_depth(truths, trial):
    gt = truths[trial]
    checked = 0
    for f in range(0, gt.n_frames, 2):
        depth = None
        for k in (0, 1):
            # With open jaws the tip (midpoint of the jaw tips) is between the jaws, and a
            # held needle may pass in front of the jaw tips; check the clear cases.
            if not gt.visible[f, k] or gt.grip_rad[f, k] >= 0.1 or gt.needle_holder[f] == k:
                continue
            u, v = np.round(gt.tip_xy[f, k]).astype(int)
            dist, (rows, cols) = ndi.distance_transform_edt(~gt.mask(f, k), return_indices=True)
            assert dist[v, u] <= 2.0, (f, k)
            depth = gt.depth(f) if depth is None else depth
            near = depth[rows[v, u], cols[v, u]]  # the tip pixel itself, or the closest tool pixel
            assert abs(float(near) - gt.tip_cam_xyz[f, k, 2]) < 0.003, (f, k)
            checked += 1
    assert checked > 5


@pytest.mark.parametrize("trial", TRIALS)
def test_open_jaws_keep_the_tip_between_them(truths, trial):
    gt = truths[trial]
    for f in range(0, gt.n_frames, 3):
        for k in (0, 1):
            if not gt.visible[f, k] or gt.needle_holder[f] == k:
                continue
            u, v = np.round(gt.tip_xy[f, k]).astype(int)
            reach_m = gt.jaw_length_m[k] + 0.0005  # a jaw plus its offset from the axis
            gap_px = reach_m * np.sin(gt.grip_rad[f, k] / 2) * gt.camera.fx / gt.tip_cam_xyz[f, k, 2]
            assert ndi.distance_transform_edt(~gt.mask(f, k))[v, u] <= gap_px + 2.5


@pytest.mark.parametrize("trial", TRIALS)
def test_visibility_and_presence(truths, trial):
    gt = truths[trial]
    w, h = gt.size_wh
    u, v = gt.tip_xy[..., 0], gt.tip_xy[..., 1]
    inside = (u >= -0.5) & (u < w - 0.5) & (v >= -0.5) & (v < h - 0.5)
    assert not np.any(gt.visible & ~inside)
    for f in range(0, gt.n_frames, 5):
        m0, m1 = gt.mask(f, 0), gt.mask(f, 1)
        assert not np.any(m0 & m1)
        assert gt.present[f, 0] == m0.any() and gt.present[f, 1] == m1.any()
    assert not np.any(gt.visible & ~gt.present)


@pytest.mark.parametrize("trial", TRIALS)
def test_depth_is_the_pad_plane_except_on_the_tools(truths, trial):
    gt = truths[trial]
    rays = gt.camera.pixel_rays().reshape(480, 640, 3)
    pad = gt.pad_offset_m / (rays @ gt.pad_normal_xyz) * rays[..., 2]
    for f in (0, gt.n_frames // 2):
        depth = gt.depth(f).astype(np.float64)
        tools = gt.mask(f, 0) | gt.mask(f, 1)
        assert np.all(depth[tools] < pad[tools])
        # Off the masks the depth is the pad's, except for tool surface that the thin needle
        # or thread covers (the masks leave those pixels out; depth ignores the thin objects).
        off = ~tools & ~np.isclose(depth, pad, rtol=0, atol=1e-6)
        assert off.sum() < 400
        assert np.all(ndi.distance_transform_edt(~tools)[off] <= 6)


def test_camera_scaled_matches_resized_pixels(truths):
    gt = truths["Suturing_B001"]
    half = gt.camera.scaled((320, 240))
    assert half.size_wh == (320, 240)
    expected = (gt.tip_xy + 0.5) * 0.5 - 0.5
    assert np.allclose(half.project(gt.tip_cam_xyz), expected, atol=1e-9)


def test_bad_requests_say_what_is_wrong(small_dataset, truths):
    gt = truths["Suturing_B001"]
    with pytest.raises(IndexError, match="out of range"):
        gt.mask(gt.n_frames, 0)
    with pytest.raises(ValueError, match="tool must be 0"):
        gt.mask(0, 2)
    with pytest.raises(FileNotFoundError, match="Suturing_B001"):
        load_ground_truth(small_dataset, "Suturing_Z009")


def test_sidecar_is_compact(small_dataset):
    for trial in TRIALS:
        folder = small_dataset / "ground_truth" / trial
        size = sum(p.stat().st_size for p in folder.iterdir())
        assert size < 400_000, (trial, size)  # 1.5 s of video; a 6 s trial stays near 1 MB


@pytest.mark.parametrize("trial", TRIALS)
def test_label_record_is_the_truth_as_a_residents_label(truths, trial):
    from labeltool.record import LabelStatus

    gt = truths[trial]
    w, h = gt.size_wh
    for tool in (0, 1):
        present = [i for i in range(gt.n_frames) if gt.mask(i, tool).any()]
        absent = [i for i in range(gt.n_frames) if not gt.mask(i, tool).any()]
        i = present[len(present) // 2]
        rec = gt.label_record(i, tool)
        assert rec.tool == ("left", "right")[tool] and rec.status is LabelStatus.ACCEPTED
        assert np.array_equal(rec.mask, gt.mask(i, tool)) and rec.visible == bool(gt.visible[i, tool])
        tip = tuple(gt.tip_xy[i, tool])
        assert rec.tip_xy == (tip if 0 <= tip[0] < w and 0 <= tip[1] < h else None)
        assert gt.label_record(i, tool, status=LabelStatus.PROPOSED).status is LabelStatus.PROPOSED
        if absent:
            empty = gt.label_record(absent[0], tool)
            assert empty.is_empty and empty.status is LabelStatus.ABSENT and empty.size_hw == (h, w)
