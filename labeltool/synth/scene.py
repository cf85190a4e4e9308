"""The static bench-top scene: suture pad plane and texture, light, tool ports, tool shapes.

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

_TEXEL_M = 0.00025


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
class Look:
    """Per-trial appearance parameters (colours are linear RGB in 0..1)."""

    pad_rgb: np.ndarray  # (3,) foam albedo
    shaft_rgb: np.ndarray  # (3,) instrument metal albedo
    light_cam_xyz: np.ndarray  # (3,) point light next to the lens, camera frame, metres
    noise_sigma: float  # sensor noise std, in 0..1 units
    jpeg_quality: int  # MJPG quality 0..100
    lens_sigma_px: float  # optical blur (Gaussian std, pixels)
    drift_amp: float  # relative amplitude of the slow exposure drift
    drift_period_s: float
    drift_phase: float  # radians
    tint_amp: np.ndarray  # (3,) relative per-channel white-balance drift
    shadow_strength: float  # darkening under a full shadow, 0..1

    @property
    def light_distance_m(self) -> float:
        """Reference light distance (to a pad 0.15 m away) for the inverse-square fall-off."""
        return float(np.linalg.norm(self.light_cam_xyz - np.array([0.0, 0.0, 0.15])))


@dataclass(frozen=True)
class Scene:
    """Everything that stays fixed within one video, plus per-pixel caches."""

    camera: CameraModel
    pad: Pad
    look: Look
    ports_cam_xyz: np.ndarray  # (2, 3) remote centres of motion, tool 0 = left, 1 = right
    rays: np.ndarray = field(repr=False)  # (H*W, 3) float32 unit pixel rays
    pad_depth: np.ndarray = field(repr=False)  # (H*W,) float32 camera z of the pad
    background: np.ndarray = field(repr=False)  # (H, W, 3) float32 shaded pad, RGB 0..1
    vignette_small: np.ndarray = field(repr=False)  # (H/8, W/8, 1) float32 lens fall-off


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


def sample_look(rng: np.random.Generator) -> Look:
    """Draw the per-trial colours, light position, noise and compression parameters."""
    pad_rgb = np.array([0.86, 0.62, 0.57]) + rng.uniform(-0.04, 0.04, 3)
    grey = rng.uniform(0.40, 0.52)
    return Look(
        pad_rgb=np.clip(pad_rgb, 0, 1),
        shaft_rgb=np.array([grey, grey * 1.01, grey * 1.05]),
        light_cam_xyz=np.array([rng.uniform(-0.015, 0.015), rng.uniform(-0.038, -0.026), -0.005]),
        noise_sigma=float(rng.uniform(0.007, 0.013)),
        jpeg_quality=int(rng.integers(68, 86)),
        lens_sigma_px=float(rng.uniform(0.6, 0.95)),
        drift_amp=float(rng.uniform(0.03, 0.07)),
        drift_period_s=float(rng.uniform(5.0, 12.0)),
        drift_phase=float(rng.uniform(0, 2 * np.pi)),
        tint_amp=rng.uniform(0.005, 0.02, 3),
        shadow_strength=float(rng.uniform(0.3, 0.45)),
    )


def sample_ports(rng: np.random.Generator, pad: Pad) -> np.ndarray:
    """Remote centres of motion ``(2, 3)``: upper-left and upper-right, near the camera."""
    left = np.array([rng.uniform(-0.14, -0.10), rng.uniform(-0.09, -0.05), rng.uniform(0.04, 0.07)])
    right = np.array([rng.uniform(0.10, 0.14), rng.uniform(-0.09, -0.05), rng.uniform(0.04, 0.07)])
    shift = np.array([pad.origin_xyz[0], 0.0, 0.0])
    return np.stack([left + shift, right + shift])


def _noise_field(rng: np.random.Generator, feature_m: float, size_hw: tuple[int, int]) -> np.ndarray:
    """Smooth unit noise ``size_hw`` (texels) with blobs about ``feature_m`` across."""
    cells = [max(2, int(round(n * _TEXEL_M / feature_m)) + 1) for n in size_hw]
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


def _tex_px(window: tuple[float, float, float, float], s_m, w_m) -> np.ndarray:
    return np.stack([(np.asarray(s_m) - window[0]) / _TEXEL_M, (window[3] - np.asarray(w_m)) / _TEXEL_M], -1)


def pad_texture(rng: np.random.Generator, look: Look, window: tuple[float, float, float, float]) -> np.ndarray:
    """The pad albedo over ``window`` (see :func:`visible_window`) at 0.25 mm per texel,
    ``(H_tex, W_tex, 3)`` float32 RGB 0..1, texel rows running from far to near.

    Foam mottling and grain, small pores, faint old puncture marks, the incision with its
    lips, and four pairs of ink dots.
    """
    w_tex = int(np.ceil((window[2] - window[0]) / _TEXEL_M)) + 1
    h_tex = int(np.ceil((window[3] - window[1]) / _TEXEL_M)) + 1
    shade = 1.0 + 0.04 * _noise_field(rng, 0.028, (h_tex, w_tex)) + 0.025 * _noise_field(rng, 0.006, (h_tex, w_tex))
    grain = rng.standard_normal((h_tex, w_tex)).astype(np.float32)
    shade += 0.025 * cv2.GaussianBlur(grain, (0, 0), 1.2) * 2.0
    tex = shade[..., None] * look.pad_rgb.astype(np.float32)[None, None, :]
    hue = _noise_field(rng, 0.04, (h_tex, w_tex))[..., None] * np.float32([0.012, -0.01, -0.004])
    tex = tex + hue
    # Pores: tiny darker specks.
    n_pores = int(w_tex * h_tex / 900)
    pores = np.zeros((h_tex, w_tex), np.float32)
    xs = rng.integers(0, w_tex, n_pores)
    ys = rng.integers(0, h_tex, n_pores)
    pores[ys, xs] = rng.uniform(0.3, 1.0, n_pores).astype(np.float32)
    pores = cv2.GaussianBlur(pores, (0, 0), 1.5) * 6.0
    tex *= (1.0 - 0.25 * np.clip(pores, 0, 1))[..., None]
    # Old puncture marks and faint ink smudges.
    marks = np.zeros((h_tex, w_tex), np.float32)
    for _ in range(int(rng.integers(4, 10))):
        c = _tex_px(window, rng.uniform(-0.03, 0.03), INCISION_CENTRE_W_M + rng.uniform(-0.04, 0.04))
        radius_px, darkness = int(rng.integers(2, 5)), float(rng.uniform(0.2, 0.5))
        cv2.circle(marks, (int(c[0]), int(c[1])), radius_px, darkness, -1, cv2.LINE_AA)
    marks = cv2.GaussianBlur(marks, (0, 0), 1.5)
    tex = tex * (1.0 - marks[..., None] * np.float32([0.35, 0.55, 0.5]))
    # Incision: a wavy dark slit with slightly raised, lighter lips.
    w_pts = INCISION_CENTRE_W_M + np.linspace(-INCISION_HALF_LENGTH_M, INCISION_HALF_LENGTH_M, 60)
    s_pts = 0.0006 * np.sin(w_pts * rng.uniform(60, 120) + rng.uniform(0, 6)) + rng.uniform(-0.001, 0.001)
    pts = np.round(_tex_px(window, s_pts, w_pts)).astype(np.int32).reshape(-1, 1, 2)
    lips = np.zeros((h_tex, w_tex), np.float32)
    cv2.polylines(lips, [pts], False, 1.0, 12, cv2.LINE_AA)
    lips = cv2.GaussianBlur(lips, (0, 0), 3.0)
    slit = np.zeros((h_tex, w_tex), np.float32)
    cv2.polylines(slit, [pts], False, 1.0, 3, cv2.LINE_AA)
    slit = cv2.GaussianBlur(slit, (0, 0), 0.8)
    tex = tex * (1.0 + 0.06 * lips[..., None])
    tex = tex * (1.0 - slit[..., None] * np.float32([0.55, 0.75, 0.72]))
    # Ink dots (entry right of the incision, exit left).
    ink = np.zeros((h_tex, w_tex), np.float32)
    r_px = DOT_RADIUS_M / _TEXEL_M
    for side in (-1.0, 1.0):
        for w_dot in DOT_W_M:
            jitter = rng.uniform(-0.0006, 0.0006, 2)  # hand-drawn dots are a little off
            c = _tex_px(window, side * DOT_S_M + jitter[0], w_dot + jitter[1])
            axes = tuple(int(r_px * v) for v in rng.uniform(0.9, 1.2, 2))
            cv2.ellipse(ink, (int(c[0]), int(c[1])), axes, float(rng.uniform(0, 180)), 0, 360, 1.0, -1, cv2.LINE_AA)
    ink = cv2.GaussianBlur(ink, (0, 0), 1.0)
    ink_rgb = np.float32([0.10, 0.09, 0.13])
    tex = tex * (1.0 - ink[..., None]) + ink[..., None] * ink_rgb
    return np.clip(tex, 0.0, 1.0).astype(np.float32)


def _pad_homography(camera: CameraModel, pad: Pad, window: tuple[float, float, float, float]) -> np.ndarray:
    """Homography from texture pixels to image pixels."""
    tex_to_sw = np.array([[_TEXEL_M, 0.0, window[0]], [0.0, -_TEXEL_M, window[3]], [0.0, 0.0, 1.0]])
    plane = np.stack([pad.e1_xyz, pad.e2_xyz, pad.origin_xyz], axis=1)
    return camera.K @ plane @ tex_to_sw


def build_scene(camera: CameraModel, rng: np.random.Generator) -> Scene:
    """Draw the pad, look and ports and precompute rays, pad depth and the lit background."""
    pad = sample_pad(rng)
    look = sample_look(rng)
    ports = sample_ports(rng, pad)
    w, h = camera.size_wh
    rays = camera.pixel_rays()
    pad_depth = plane_ray_depth(rays, pad.normal_xyz, pad.offset_m).astype(np.float32)
    rays = rays.astype(np.float32)
    if not np.all(np.isfinite(pad_depth)):
        raise ValueError("the pad does not fill the view; the sampled camera looks past it")
    window = visible_window(camera, pad)
    albedo = cv2.warpPerspective(
        pad_texture(rng, look, window), _pad_homography(camera, pad, window), (w, h),
        flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101,
    )
    # Static Lambert + broad sheen from the light next to the lens.
    z = pad_depth / rays[:, 2]
    pts = rays * z[:, None]
    to_light = look.light_cam_xyz - pts
    dist = np.linalg.norm(to_light, axis=1)
    l_dir = to_light / dist[:, None]
    cos_i = np.clip(l_dir @ pad.normal_xyz, 0.0, 1.0)
    fall = (float(np.linalg.norm(look.light_cam_xyz - pad.origin_xyz)) / dist) ** 2
    half = unit(l_dir - rays)
    sheen = np.clip(half @ pad.normal_xyz, 0.0, 1.0) ** 24
    lit = (0.30 + 0.78 * cos_i * fall).reshape(h, w, 1).astype(np.float32)
    background = albedo * lit + (0.07 * sheen).reshape(h, w, 1).astype(np.float32)
    sw, sh = max(w // 8, 2), max(h // 8, 2)
    u, v = np.meshgrid(np.linspace(0, w - 1, sw), np.linspace(0, h - 1, sh))
    r2 = ((u - camera.cx) / (0.5 * w)) ** 2 + ((v - camera.cy) / (0.5 * w)) ** 2
    vignette = (1.0 - 0.28 * r2 ** 1.1).clip(0.3, 1.0)[..., None].astype(np.float32)
    return Scene(
        camera=camera, pad=pad, look=look, ports_cam_xyz=ports, rays=rays,
        pad_depth=pad_depth, background=background.astype(np.float32), vignette_small=vignette,
    )


def tool_capsules(tip_xyz: np.ndarray, rot: np.ndarray, grip_rad: float, port_xyz: np.ndarray) -> np.ndarray:
    """The six capsules of one instrument, ``(6, 7)`` rows ``[a_xyz, b_xyz, radius]``.

    Args:
        tip_xyz: ``(3,)`` the tool tip, camera frame, metres: the midpoint of the two jaw
            tips, each jaw tip being the centre of that jaw's rounded distal end.
        rot: ``(3, 3)`` tool rotation in the camera frame, columns ``x`` (jaw-opening
            direction), ``y``, ``z`` (jaw axis towards the tip).
        grip_rad: jaw opening angle in radians (0 = closed; negative treated as closed).
        port_xyz: ``(3,)`` remote centre of motion the shaft passes through.

    Rows follow ``PART_NAMES``: shaft, clevis, then each jaw as a wider proximal and a
    narrower distal capsule. The shaft starts beyond the port and is clipped to
    ``z >= NEAR_CLIP_M``.
    """
    x_dir, z_dir = rot[:, 0], rot[:, 2]
    half = 0.5 * max(float(grip_rad), 0.0)
    pivot = jaw_pivot(tip_xyz, rot, grip_rad)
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
        mid = start + JAW_SPLIT * JAW_LENGTH_M * jaw_dir
        rows.append(np.r_[start, mid, JAW_RADIUS_M])
        rows.append(np.r_[mid, start + JAW_LENGTH_M * jaw_dir, JAW_TIP_RADIUS_M])
    return np.stack(rows)


def jaw_pivot(tip_xyz: np.ndarray, rot: np.ndarray, grip_rad: float) -> np.ndarray:
    """``(3,)`` the jaws' hinge for a tip position, rotation and opening (camera frame)."""
    return tip_xyz - JAW_LENGTH_M * np.cos(0.5 * max(float(grip_rad), 0.0)) * rot[:, 2]
