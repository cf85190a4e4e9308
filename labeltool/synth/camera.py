"""Pinhole camera of the synthetic bench-top scene and its pose in the robot frame.

Conventions: the camera frame has ``x`` right, ``y`` down, ``z`` forward (optical axis),
metres. Pixel ``(u, v)`` = (column, row) with pixel centres at integer coordinates, so a
pixel's centre ray is ``((u - cx) / fx, (v - cy) / fy, 1)``. The "world" frame is the robot
(kinematics) frame: ``X_world = R_world_from_cam @ X_cam + t_world_from_cam``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from labeltool.synth.geometry import euler_zyx


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics for an image of ``size_wh`` pixels plus the fixed camera-to-robot pose."""

    fx: float
    fy: float
    cx: float
    cy: float
    size_wh: tuple[int, int]
    R_world_from_cam: np.ndarray = field(repr=False)
    t_world_from_cam: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        rot = np.asarray(self.R_world_from_cam, dtype=np.float64)
        trans = np.asarray(self.t_world_from_cam, dtype=np.float64)
        if rot.shape != (3, 3):
            raise ValueError(f"R_world_from_cam must have shape (3, 3), got {rot.shape}")
        if trans.shape != (3,):
            raise ValueError(f"t_world_from_cam must have shape (3,), got {trans.shape}")
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise ValueError("R_world_from_cam must be a proper rotation matrix (R R^T = I, det 1)")
        w, h = (int(s) for s in self.size_wh)
        if w <= 0 or h <= 0:
            raise ValueError(f"size_wh must be two positive ints, got {self.size_wh}")
        object.__setattr__(self, "size_wh", (w, h))
        object.__setattr__(self, "R_world_from_cam", rot)
        object.__setattr__(self, "t_world_from_cam", trans)

    @property
    def K(self) -> np.ndarray:
        """``(3, 3)`` intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, xyz_cam: np.ndarray) -> np.ndarray:
        """Project camera-frame points ``(..., 3)`` metres to pixels ``(..., 2)`` (u, v).

        Points with ``z <= 0`` (behind the camera) project to ``nan``.
        """
        p = np.asarray(xyz_cam, dtype=np.float64)
        if p.shape[-1] != 3:
            raise ValueError(f"xyz_cam must have shape (..., 3), got {p.shape}")
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(z > 0, 1.0 / z, np.nan)
        return np.stack([self.fx * p[..., 0] * inv + self.cx, self.fy * p[..., 1] * inv + self.cy], -1)

    def scaled(self, size_wh: tuple[int, int]) -> CameraModel:
        """The same camera for the image resized to ``size_wh`` (pixel-centre convention)."""
        w, h = (int(s) for s in size_wh)
        if w <= 0 or h <= 0:
            raise ValueError(f"size_wh must be two positive ints, got {size_wh}")
        sx = w / self.size_wh[0]
        sy = h / self.size_wh[1]
        return CameraModel(
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5,
            size_wh=(w, h),
            R_world_from_cam=self.R_world_from_cam,
            t_world_from_cam=self.t_world_from_cam,
        )

    def cam_to_world(self, xyz_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(..., 3)`` -> robot-frame points ``(..., 3)``, metres."""
        return np.asarray(xyz_cam, dtype=np.float64) @ self.R_world_from_cam.T + self.t_world_from_cam

    def world_to_cam(self, xyz_world: np.ndarray) -> np.ndarray:
        """Robot-frame points ``(..., 3)`` -> camera-frame points ``(..., 3)``, metres."""
        return (np.asarray(xyz_world, dtype=np.float64) - self.t_world_from_cam) @ self.R_world_from_cam

    def pixel_rays(self) -> np.ndarray:
        """Unit ray directions through every pixel centre, ``(H * W, 3)`` row-major."""
        w, h = self.size_wh
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        d = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], -1)
        d = d.reshape(-1, 3)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def to_json(self) -> dict:
        """A JSON-ready dict (lists of floats); the inverse is :func:`camera_from_json`."""
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "size_wh": list(self.size_wh),
            "R_world_from_cam": self.R_world_from_cam.tolist(),
            "t_world_from_cam": self.t_world_from_cam.tolist(),
        }


def camera_from_json(data: dict) -> CameraModel:
    """Rebuild a :class:`CameraModel` from :meth:`CameraModel.to_json` output."""
    return CameraModel(
        fx=float(data["fx"]),
        fy=float(data["fy"]),
        cx=float(data["cx"]),
        cy=float(data["cy"]),
        size_wh=tuple(data["size_wh"]),
        R_world_from_cam=np.asarray(data["R_world_from_cam"], dtype=np.float64),
        t_world_from_cam=np.asarray(data["t_world_from_cam"], dtype=np.float64),
    )


def sample_camera(
    surgeon_rng: np.random.Generator, trial_rng: np.random.Generator, size_wh: tuple[int, int]
) -> CameraModel:
    """Draw an endoscope-like camera: a per-surgeon setup plus a mild per-trial change.

    Intrinsics are drawn for 640x480 (fx ~ 650-780 px) and scaled to ``size_wh``; the
    robot-from-camera rotation is tens of degrees about every axis and the translation is
    about 0.1 m, as for a da Vinci endoscope relative to the PSM base frame.
    """
    yaw, pitch, roll = np.deg2rad(
        [surgeon_rng.uniform(25, 55), surgeon_rng.uniform(-35, -15), surgeon_rng.uniform(110, 140)]
    )
    t_base = np.array(
        [surgeon_rng.uniform(-0.07, -0.03), surgeon_rng.uniform(0.05, 0.09), surgeon_rng.uniform(-0.14, -0.10)]
    )
    f_base = surgeon_rng.uniform(650.0, 780.0)
    jitter = np.deg2rad(trial_rng.uniform(-2.0, 2.0, size=3))
    rot = euler_zyx(yaw + jitter[0], pitch + jitter[1], roll + jitter[2])
    trans = t_base + trial_rng.uniform(-0.005, 0.005, size=3)
    fx = f_base * trial_rng.uniform(0.985, 1.015)
    fy = fx * trial_rng.uniform(0.995, 1.005)
    native = CameraModel(
        fx=float(fx),
        fy=float(fy),
        cx=float(319.5 + trial_rng.uniform(-8, 8)),
        cy=float(239.5 + trial_rng.uniform(-6, 6)),
        size_wh=(640, 480),
        R_world_from_cam=rot,
        t_world_from_cam=trans,
    )
    return native if tuple(size_wh) == (640, 480) else native.scaled(size_wh)
