"""Geometry kernels: ray-capsule hits, the z-buffer's depth order, the camera model."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.synth import CameraModel
from labeltool.synth.geometry import ray_capsule_hits, rotation_about_axis, rotation_log, unit
from labeltool.synth.render import zbuffer


def _camera(size_wh=(160, 120), f=150.0) -> CameraModel:
    return CameraModel(fx=f, fy=f, cx=size_wh[0] / 2 - 0.5, cy=size_wh[1] / 2 - 0.5, size_wh=size_wh,
                       R_world_from_cam=rotation_about_axis([1, 2, 3], 0.7),
                       t_world_from_cam=np.array([0.1, 0, -0.05]))


def test_ray_capsule_hits_lie_on_the_surface_and_misses_stay_clear():
    rng = np.random.default_rng(1)
    a, b, r = np.array([0.01, 0.0, 0.15]), np.array([-0.02, 0.01, 0.17]), 0.004
    rays = unit(np.c_[rng.uniform(-0.25, 0.2, 5000), rng.uniform(-0.1, 0.12, 5000), np.ones(5000)])
    which, t, normal = ray_capsule_hits(rays, a, b, r)
    assert 100 < which.size < 5000
    p = rays[which] * t[:, None]
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
    assert np.allclose(np.linalg.norm(p - (a + s[:, None] * ab), axis=1), r, atol=1e-12)
    assert np.allclose(np.linalg.norm(normal, axis=1), 1.0)
    assert np.all(np.sum(normal * rays[which], axis=1) <= 1e-9)  # front faces
    missed = np.setdiff1d(np.arange(len(rays)), which)
    seg = a + np.linspace(0, 1, 300)[:, None] * ab
    for i in missed[::50]:
        closest = np.linalg.norm(seg - (seg @ rays[i])[:, None] * rays[i], axis=1).min()
        assert closest > r - 1e-5


def test_zbuffer_gives_crossing_pixels_to_the_nearer_tool():
    cam = _camera()
    rays = cam.pixel_rays()
    pad = np.full(rays.shape[0], 0.3)
    caps = np.zeros((2, 1, 7))
    caps[0, 0] = [-0.05, 0.0, 0.15, 0.05, 0.0, 0.15, 0.005]  # horizontal, nearer
    caps[1, 0] = [0.0, -0.05, 0.2, 0.0, 0.05, 0.2, 0.005]  # vertical, farther
    zb = zbuffer(cam, rays, pad, caps)
    centre = 60 * 160 + 80
    assert zb.owner[centre] == 0 and zb.z[centre] == pytest.approx(0.145, abs=1e-4)
    parts = 6  # owner = parts * tool + part
    above = 30 * 160 + 80  # only the farther, vertical capsule is there
    assert zb.owner[above] == parts * 1 + 0 and zb.z[above] == pytest.approx(0.195, abs=1e-3)
    corner = 5 * 160 + 5
    assert zb.owner[corner] == -1 and zb.z[corner] == 0.3


def test_rotation_log_inverts_rodrigues():
    for axis, angle in (([1, 0, 0], 0.3), ([0.2, -1, 0.5], 2.5), ([0, 0, 1], 1e-8)):
        vec = rotation_log(rotation_about_axis(axis, angle))
        assert np.allclose(vec, unit(np.asarray(axis, float)) * angle, atol=1e-9)


def test_camera_round_trips_and_validates():
    cam = _camera()
    pts = np.array([[0.01, -0.02, 0.2], [0.0, 0.0, 0.1]])
    assert np.allclose(cam.world_to_cam(cam.cam_to_world(pts)), pts)
    uv = cam.project(pts)
    assert np.allclose(uv[1], [cam.cx, cam.cy])
    assert np.all(np.isnan(cam.project(np.array([0.0, 0.0, -1.0]))))
    with pytest.raises(ValueError, match="proper rotation"):
        CameraModel(fx=1, fy=1, cx=0, cy=0, size_wh=(4, 4), R_world_from_cam=np.eye(3) * 2,
                    t_world_from_cam=np.zeros(3))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        CameraModel(fx=1, fy=1, cx=0, cy=0, size_wh=(4, 4), R_world_from_cam=np.eye(3), t_world_from_cam=np.zeros(2))
