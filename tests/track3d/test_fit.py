"""The camera-to-world fit, camera models and reading depth at a tip."""

import numpy as np
import pytest

from labeltool.synth.camera import CameraModel
from labeltool.synth.geometry import euler_zyx
from labeltool.track3d.camera import (
    Intrinsics,
    intrinsics_from_video_json,
    paper_xyz,
    parse_intrinsics,
    pinhole_xyz,
)
from labeltool.track3d.errors import EvaluationError
from labeltool.track3d.fit import FitError, fit_affine, sample_fit_indices
from labeltool.track3d.tipdepth import depth_at_tip


def test_fit_recovers_a_known_transform_from_noisy_points():
    rng = np.random.default_rng(3)
    rot = euler_zyx(0.7, -0.4, 2.1)
    t = np.array([-0.05, 0.07, -0.12])
    xc = rng.uniform([-0.04, -0.03, 0.12], [0.04, 0.03, 0.18], size=(400, 3))
    xw = xc @ rot + t + rng.normal(0, 0.0002, size=(400, 3))  # 0.2 mm kinematic noise
    fit = fit_affine(xc, xw)
    assert np.abs(fit.R - rot).max() < 0.02
    assert np.abs(fit.t - t).max() < 0.003
    assert fit.residual_rms_m == pytest.approx(0.0002, rel=0.15)
    held_out = rng.uniform([-0.04, -0.03, 0.12], [0.04, 0.03, 0.18], size=(50, 3))
    assert np.abs(fit.apply(held_out) - (held_out @ rot + t)).max() < 0.0005
    assert np.allclose(fit.invert(fit.apply(held_out)), held_out)


def test_fit_absorbs_the_paper_mode_scales():
    # Xc = [u, v, relative depth]: pixels and a unitless depth; the world is an affine map of them.
    rng = np.random.default_rng(4)
    xc = np.c_[rng.uniform(0, 640, 300), rng.uniform(0, 480, 300), rng.uniform(0.2, 0.9, 300)]
    true_r = np.array([[1e-4, 2e-5, -3e-5], [-1e-5, 1.2e-4, 4e-5], [0.03, -0.02, 0.05]])
    xw = xc @ true_r + [0.01, 0.02, -0.1]
    assert np.allclose(fit_affine(xc, xw).apply(xc), xw, atol=1e-9)


@pytest.mark.parametrize(
    "xc, message",
    [
        (np.zeros((3, 3)), "at least 4 points"),                                 # too few
        (np.c_[np.arange(10.0), np.arange(10.0), np.full(10, 0.5)], "do not vary"),  # constant depth
        (np.c_[np.arange(10.0), 2 * np.arange(10.0), np.arange(10.0) ** 2], "degenerate"),  # coplanar
        (np.array([[0, 0, np.nan]] * 5), "finite"),                              # missing depth
    ],
)
def test_fit_refuses_points_it_cannot_use(xc, message):
    with pytest.raises(FitError, match=message):
        fit_affine(xc, np.ones_like(xc))


def test_fit_frame_sample_is_seeded_and_bounded():
    a = sample_fit_indices(100, 10, seed=(1, 0))
    assert np.array_equal(a, sample_fit_indices(100, 10, seed=(1, 0)))
    assert not np.array_equal(a, sample_fit_indices(100, 10, seed=(2, 0)))
    assert len(set(a.tolist())) == 10 and np.all(np.diff(a) > 0)
    with pytest.raises(FitError, match="only 84 frames exist; pass --fit-frames 83 or fewer"):
        sample_fit_indices(84, 1000, seed=0)
    with pytest.raises(FitError, match="leaving none to evaluate"):
        sample_fit_indices(84, 84, seed=0)


def test_pinhole_back_projection_inverts_the_synthetic_camera_projection():
    cam = CameraModel(fx=710.0, fy=705.0, cx=322.0, cy=236.5, size_wh=(640, 480),
                      R_world_from_cam=np.eye(3), t_world_from_cam=np.zeros(3))
    pts = np.array([[0.01, -0.02, 0.14], [-0.03, 0.015, 0.17]])
    uv = cam.project(pts)
    intr = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, cam.size_wh)
    assert np.allclose(pinhole_xyz(uv, pts[:, 2], intr), pts)
    half = intr.scaled((320, 240))
    ref = cam.scaled((320, 240))
    assert (half.fx, half.fy, half.cx, half.cy) == pytest.approx((ref.fx, ref.fy, ref.cx, ref.cy))
    assert np.allclose(paper_xyz(uv, np.array([0.3, 0.4])), np.c_[uv, [0.3, 0.4]])


def test_intrinsics_sources_and_their_errors():
    assert parse_intrinsics("700, 700, 319.5, 239.5", (640, 480)).cx == 319.5
    with pytest.raises(EvaluationError, match="is not fx,fy,cx,cy"):
        parse_intrinsics("700,700", (640, 480))
    with pytest.raises(EvaluationError, match="fx, fy > 0"):
        parse_intrinsics("0,700,320,240", (640, 480))
    native = intrinsics_from_video_json({"fx": 800, "fy": 800, "cx": 639.5, "cy": 479.5},
                                        native_size_wh=(1280, 960), size_wh=(640, 480))
    assert (native.fx, native.cx) == pytest.approx((400.0, 319.5))
    assert intrinsics_from_video_json({"fx": 800}, native_size_wh=(640, 480), size_wh=(640, 480)) is None


def test_depth_between_open_jaws_reads_the_jaws_not_the_background():
    depth = np.full((40, 40), 0.30, np.float32)   # the pad, far behind
    mask = np.zeros((40, 40), bool)
    mask[10:30, 12:16] = True                       # jaw A
    mask[10:30, 25:29] = True                       # jaw B
    depth[mask] = 0.15
    depth[10:30, 25:29] = 0.16
    tip = (20.0, 12.0)                              # midway between the jaws
    assert depth_at_tip(depth, tip, mask, rule="pixel") == pytest.approx(0.30)
    assert depth_at_tip(depth, tip, mask) == pytest.approx(0.155)
    assert depth_at_tip(depth, (13.0, 20.0), mask) == pytest.approx(0.15)  # on the mask: its own pixel
    assert depth_at_tip(depth, tip, np.zeros_like(mask)) == pytest.approx(0.30)  # no mask near: the pixel
    with pytest.raises(ValueError, match="same"):
        depth_at_tip(depth, tip, mask[:10])
