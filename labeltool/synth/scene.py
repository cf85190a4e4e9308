"""The static bench-top scene: the surface plane, the tool ports, the instruments' shapes.

All 3D quantities are in the camera frame, metres. The pad is a plane; points on or above
it are written in pad coordinates ``swh = (s, w, h)``: ``s`` along the pad towards image
right, ``w`` along the pad away from the viewer (up in the image), ``h`` height above the
surface. The incision runs along ``w`` at ``s = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from labeltool.synth.camera import CameraModel
from labeltool.synth.geometry import plane_ray_depth, unit
from labeltool.synth.presets import Look

# Instrument dimensions (an 8 mm da Vinci needle driver), metres.
SHAFT_RADIUS_M = 0.0040
CLEVIS_RADIUS_M = 0.0031
CLEVIS_LENGTH_M = 0.0065
JAW_LENGTH_M = 0.0100  # pivot to the centre of a jaw's rounded distal end
JAW_RADIUS_M = 0.0011  # proximal half of a jaw
JAW_TIP_RADIUS_M = 0.00065  # distal half of a jaw
JAW_SPLIT = 0.5  # where a jaw narrows, as a fraction of its length
JAW_OFFSET_M = 0.0004
NEAR_CLIP_M = 0.03
PART_NAMES = ("shaft", "clevis", "jaw_a", "jaw_a_tip", "jaw_b", "jaw_b_tip")

# Suture pad marks, pad coordinates (s, w) in metres.
# The marks sit a little nearer than the optical axis: the tools work above them, and
# height above the pad moves them up in the image, so the action ends up mid-frame.
INCISION_CENTRE_W_M = -0.010
DOT_W_M = INCISION_CENTRE_W_M + np.array([0.026, 0.009, -0.008, -0.025])
DOT_S_M = 0.011
DOT_RADIUS_M = 0.0009
INCISION_HALF_LENGTH_M = 0.042

TEXEL_M = 0.00025


@dataclass(frozen=True)
class ToolShape:
    """The jaws of one instrument, metres: a needle driver's are short and broad, a
    grasper's longer and slimmer."""

    kind: str
    jaw_length_m: float  # pivot to the centre of a jaw's rounded distal end
    jaw_radius_m: float  # proximal part of a jaw
    jaw_tip_radius_m: float  # distal part
    jaw_split: float  # where a jaw narrows, as a fraction of its length


TOOL_SHAPES = {
    "needle_driver": ToolShape("needle_driver", JAW_LENGTH_M, JAW_RADIUS_M, JAW_TIP_RADIUS_M, JAW_SPLIT),
    "grasper": ToolShape("grasper", 0.0115, 0.0009, 0.00045, 0.35),
}
NEEDLE_DRIVER = TOOL_SHAPES["needle_driver"]


@dataclass(frozen=True)
class Pad:
    """The suture pad plane: origin on the surface and an orthonormal frame, camera frame."""

    origin_xyz: np.ndarray
    e1_xyz: np.ndarray
    e2_xyz: np.ndarray
    normal_xyz: np.ndarray

    @property
    def offset_m(self) -> float:
        """``d`` in the plane equation ``normal . X = d`` (camera frame)."""
        return float(self.normal_xyz @ self.origin_xyz)

    def to_cam(self, swh: np.ndarray) -> np.ndarray:
        """Pad coordinates ``(..., 3)`` (s, w, h) -> camera-frame points ``(..., 3)``."""
        p = np.asarray(swh, dtype=np.float64)
        return self.origin_xyz + p[..., :1] * self.e1_xyz + p[..., 1:2] * self.e2_xyz + p[..., 2:3] * self.normal_xyz

    def from_cam(self, xyz: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(..., 3)`` -> pad coordinates ``(..., 3)``."""
        d = np.asarray(xyz, dtype=np.float64) - self.origin_xyz
        return np.stack([d @ self.e1_xyz, d @ self.e2_xyz, d @ self.normal_xyz], axis=-1)


@dataclass(frozen=True)
class Scene:
    """Everything that stays fixed within one video, plus per-pixel caches."""

    camera: CameraModel
    pad: Pad
    look: Look
    ports_cam_xyz: np.ndarray  # (2, 3) remote centres of motion, tool 0 = left, 1 = right
    tool_shapes: tuple[ToolShape, ToolShape]
    rays: np.ndarray = field(repr=False)  # (H*W, 3) float32 unit pixel rays
    pad_depth: np.ndarray = field(repr=False)  # (H*W,) float32 camera z of the pad
    background: np.ndarray = field(repr=False)  # (H, W, 3) float32 lit surface and clutter, RGB 0..1
    vignette_small: np.ndarray = field(repr=False)  # (H/8, W/8, 1) float32 lens fall-off
    fov: np.ndarray = field(repr=False)  # (H, W) float32 1 inside the field of view, 0 outside
    glint: np.ndarray | None = field(repr=False, default=None)  # (H, W, 1) flickering clutter highlights


def sample_pad(rng: np.random.Generator) -> Pad:
    """An obliquely viewed pad, 0.13-0.165 m ahead on the optical axis and tilted 30-42
    degrees, so that everything in view lies about 0.10-0.25 m from the camera."""
    tilt = np.deg2rad(rng.uniform(30.0, 42.0))
    yaw = np.deg2rad(rng.uniform(-4.0, 4.0))
    depth = rng.uniform(0.13, 0.165)
    e1 = np.array([np.cos(yaw), np.sin(yaw) * np.cos(tilt), -np.sin(yaw) * np.sin(tilt)])
    e2 = np.array([0.0, -np.cos(tilt), np.sin(tilt)])
    e2 = unit(e2 - (e2 @ e1) * e1)
    normal = np.cross(e1, e2)  # points towards the camera (negative z)
    origin = np.array([rng.uniform(-0.004, 0.004), rng.uniform(-0.002, 0.006), depth])
    return Pad(origin_xyz=origin, e1_xyz=unit(e1), e2_xyz=e2, normal_xyz=unit(normal))


def sample_ports(rng: np.random.Generator, pad: Pad) -> np.ndarray:
    """Remote centres of motion ``(2, 3)``, near the camera and well outside the view.

    Most trials have the tools come in through the left and right frame edges (upper half,
    shafts sloping down to the pad, as in JIGSAWS); now and then a tool comes in
    from below, through the bottom edge on its own side (one trial in six).
    """
    ports = []
    for side in (-1.0, 1.0):
        if rng.random() < 0.08:
            port = [side * rng.uniform(0.04, 0.07), rng.uniform(0.09, 0.12), rng.uniform(0.055, 0.075)]
        else:
            port = [side * rng.uniform(0.11, 0.15), rng.uniform(-0.07, -0.02), rng.uniform(0.045, 0.075)]
        ports.append(np.array(port) + np.array([pad.origin_xyz[0], 0.0, 0.0]))
    return np.stack(ports)


def noise_field(rng: np.random.Generator, feature_m: float, size_hw: tuple[int, int]) -> np.ndarray:
    """Smooth unit noise ``size_hw`` (texels) with blobs about ``feature_m`` across."""
    cells = [max(2, int(round(n * TEXEL_M / feature_m)) + 1) for n in size_hw]
    small = rng.standard_normal(cells).astype(np.float32)
    return cv2.resize(small, (size_hw[1], size_hw[0]), interpolation=cv2.INTER_CUBIC)


def visible_window(camera: CameraModel, pad: Pad, margin_m: float = 0.006) -> tuple[float, float, float, float]:
    """``(s_min, w_min, s_max, w_max)`` of the pad region the camera sees, plus a margin."""
    w, h = camera.size_wh
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1], [w / 2, 0], [w / 2, h - 1]], float)
    rays = np.c_[(corners[:, 0] - camera.cx) / camera.fx, (corners[:, 1] - camera.cy) / camera.fy, np.ones(6)]
    z = plane_ray_depth(rays, pad.normal_xyz, pad.offset_m)
    if not np.all(np.isfinite(z)):
        raise ValueError("the pad does not fill the view; the sampled camera looks past it")
    sw = pad.from_cam(rays * z[:, None])[:, :2]
    lo, hi = sw.min(axis=0) - margin_m, sw.max(axis=0) + margin_m
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def tex_px(window: tuple[float, float, float, float], s_m, w_m) -> np.ndarray:
    return np.stack([(np.asarray(s_m) - window[0]) / TEXEL_M, (window[3] - np.asarray(w_m)) / TEXEL_M], -1)


def pad_homography(camera: CameraModel, pad: Pad, window: tuple[float, float, float, float]) -> np.ndarray:
    """Homography from texture pixels to image pixels."""
    tex_to_sw = np.array([[TEXEL_M, 0.0, window[0]], [0.0, -TEXEL_M, window[3]], [0.0, 0.0, 1.0]])
    plane = np.stack([pad.e1_xyz, pad.e2_xyz, pad.origin_xyz], axis=1)
    return camera.K @ plane @ tex_to_sw


def tool_capsules(tip_xyz: np.ndarray, rot: np.ndarray, grip_rad: float, port_xyz: np.ndarray,
                  shape: ToolShape = NEEDLE_DRIVER) -> np.ndarray:
    """The six capsules of one instrument, ``(6, 7)`` rows ``[a_xyz, b_xyz, radius]``.

    Args:
        tip_xyz: ``(3,)`` the tool tip, camera frame, metres: the midpoint of the two jaw
            tips, each jaw tip being the centre of that jaw's rounded distal end.
        rot: ``(3, 3)`` tool rotation in the camera frame, columns ``x`` (jaw-opening
            direction), ``y``, ``z`` (jaw axis towards the tip).
        grip_rad: jaw opening angle in radians (0 = closed; negative treated as closed).
        port_xyz: ``(3,)`` remote centre of motion the shaft passes through.
        shape: the jaws (:data:`TOOL_SHAPES`).

    Rows follow ``PART_NAMES``: shaft, clevis, then each jaw as a wider proximal and a
    narrower distal capsule. The shaft starts beyond the port and is clipped to
    ``z >= NEAR_CLIP_M``.
    """
    x_dir, z_dir = rot[:, 0], rot[:, 2]
    half = 0.5 * max(float(grip_rad), 0.0)
    pivot = jaw_pivot(tip_xyz, rot, grip_rad, shape.jaw_length_m)
    joint = pivot - CLEVIS_LENGTH_M * z_dir
    shaft_dir = unit(joint - port_xyz)
    far = port_xyz - 0.03 * shaft_dir
    if far[2] < NEAR_CLIP_M:
        frac = (joint[2] - NEAR_CLIP_M) / max(joint[2] - far[2], 1e-9)
        far = joint + (far - joint) * frac
    rows = [np.r_[far, joint, SHAFT_RADIUS_M], np.r_[joint, pivot, CLEVIS_RADIUS_M]]
    for sign in (1.0, -1.0):
        start = pivot + sign * JAW_OFFSET_M * x_dir
        jaw_dir = np.cos(half) * z_dir + sign * np.sin(half) * x_dir
        mid = start + shape.jaw_split * shape.jaw_length_m * jaw_dir
        rows.append(np.r_[start, mid, shape.jaw_radius_m])
        rows.append(np.r_[mid, start + shape.jaw_length_m * jaw_dir, shape.jaw_tip_radius_m])
    return np.stack(rows)


def jaw_pivot(tip_xyz: np.ndarray, rot: np.ndarray, grip_rad: float, jaw_length_m: float = JAW_LENGTH_M) -> np.ndarray:
    """``(3,)`` the jaws' hinge for a tip position, rotation and opening (camera frame)."""
    return tip_xyz - jaw_length_m * np.cos(0.5 * max(float(grip_rad), 0.0)) * rot[:, 2]
