"""Surface textures of the scene presets, in pad-plane texture space (0.25 mm per texel).

Each function draws the albedo of the plane the tools work over (the pad plane of
:mod:`labeltool.synth.scene`, rows running from far to near) for the visible ``window`` and
returns a :class:`Surface`; :func:`labeltool.synth.backdrop.build_scene` warps it into the
image and lights it. Everything here is static within a video.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from labeltool.synth.camera import CameraModel
from labeltool.synth.geometry import plane_ray_depth
from labeltool.synth.presets import Look
from labeltool.synth.scene import (
    DOT_RADIUS_M,
    DOT_S_M,
    DOT_W_M,
    INCISION_CENTRE_W_M,
    INCISION_HALF_LENGTH_M,
    TEXEL_M,
    Pad,
    noise_field,
    tex_px,
)

Window = tuple[float, float, float, float]


@dataclass
class Surface:
    """Texture-space layers, all ``(H_tex, W_tex)`` (albedo with 3 channels), float32."""

    albedo: np.ndarray  # RGB 0..1
    relief: np.ndarray | None = None  # multiplicative shading of raised parts (the pad rim)
    wet: np.ndarray | None = None  # specular highlight strength (wet tissue), 0..1
    pad_alpha: np.ndarray | None = None  # 1 on the suture pad (clutter stays off it)


def _size(window: Window) -> tuple[int, int]:
    return (int(np.ceil((window[3] - window[1]) / TEXEL_M)) + 1, int(np.ceil((window[2] - window[0]) / TEXEL_M)) + 1)


def _grid_sw(window: Window, size_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Pad coordinates ``(s, w)`` of every texel, each ``(H_tex, W_tex)``."""
    h_tex, w_tex = size_hw
    s = (window[0] + TEXEL_M * np.arange(w_tex, dtype=np.float32))[None, :]
    w = (window[3] - TEXEL_M * np.arange(h_tex, dtype=np.float32))[:, None]
    return np.broadcast_to(s, size_hw), np.broadcast_to(w, size_hw)


def _marks(rng: np.random.Generator, window: Window, tex: np.ndarray, half_length_m: float, dot_rgb: np.ndarray,
           line_rgb: np.ndarray | None = None, lips: float = 0.0) -> np.ndarray:
    """The incision (a wavy slit with raised lips, plus a drawn line when ``line_rgb`` is
    given) and four pairs of dots (entry right of the incision, exit left)."""
    size_hw = tex.shape[:2]
    w_pts = INCISION_CENTRE_W_M + np.linspace(-half_length_m, half_length_m, 60)
    s_pts = 0.0006 * np.sin(w_pts * rng.uniform(60, 120) + rng.uniform(0, 6)) + rng.uniform(-0.001, 0.001)
    pts = np.round(tex_px(window, s_pts, w_pts)).astype(np.int32).reshape(-1, 1, 2)
    if lips:
        lip = np.zeros(size_hw, np.float32)
        cv2.polylines(lip, [pts], False, 1.0, 12, cv2.LINE_AA)
        tex = tex * (1.0 + lips * cv2.GaussianBlur(lip, (0, 0), 3.0)[..., None])
    slit = np.zeros(size_hw, np.float32)
    cv2.polylines(slit, [pts], False, 1.0, 3, cv2.LINE_AA)
    slit = cv2.GaussianBlur(slit, (0, 0), 0.8)
    tex = tex * (1.0 - slit[..., None] * np.float32([0.55, 0.75, 0.72]))
    if line_rgb is not None:
        line = np.zeros(size_hw, np.float32)
        cv2.polylines(line, [pts], False, 1.0, 2, cv2.LINE_AA)
        line = cv2.GaussianBlur(line, (0, 0), 1.0) * 0.85
        tex = tex * (1.0 - line[..., None]) + line[..., None] * line_rgb.astype(np.float32)
    ink = np.zeros(size_hw, np.float32)
    r_px = DOT_RADIUS_M / TEXEL_M
    for side in (-1.0, 1.0):
        for w_dot in DOT_W_M:
            jitter = rng.uniform(-0.0006, 0.0006, 2)  # hand-drawn dots are a little off
            c = tex_px(window, side * DOT_S_M + jitter[0], w_dot + jitter[1])
            axes = tuple(int(r_px * v) for v in rng.uniform(0.9, 1.2, 2))
            cv2.ellipse(ink, (int(c[0]), int(c[1])), axes, float(rng.uniform(0, 180)), 0, 360, 1.0, -1, cv2.LINE_AA)
    ink = cv2.GaussianBlur(ink, (0, 0), 1.0)
    return tex * (1.0 - ink[..., None]) + ink[..., None] * dot_rgb.astype(np.float32)


def _mottle(rng: np.random.Generator, size_hw: tuple[int, int], big: float, small: float, grain: float) -> np.ndarray:
    """``1 +`` smooth noise at two scales plus fine grain, ``(H_tex, W_tex)`` float32."""
    shade = 1.0 + big * noise_field(rng, 0.028, size_hw) + small * noise_field(rng, 0.006, size_hw)
    fine = rng.standard_normal(size_hw).astype(np.float32)
    return shade + grain * cv2.GaussianBlur(fine, (0, 0), 1.2)


def _specks(rng: np.random.Generator, size_hw: tuple[int, int], per_texel: float, blur: float) -> np.ndarray:
    """Sparse random specks (pores, punctures), blurred, 0..1."""
    n = int(size_hw[0] * size_hw[1] * per_texel)
    out = np.zeros(size_hw, np.float32)
    out[rng.integers(0, size_hw[0], n), rng.integers(0, size_hw[1], n)] = rng.uniform(0.3, 1.0, n).astype(np.float32)
    return np.clip(cv2.GaussianBlur(out, (0, 0), blur) * 6.0, 0.0, 1.0)


def _pink_pad(rng: np.random.Generator, look: Look, window: Window, camera: CameraModel, pad: Pad) -> Surface:
    """The original look: a pink foam pad filling the view (mottling, grain, pores, faint old
    puncture marks, the incision with its lips, four pairs of dark ink dots)."""
    size = _size(window)
    tex = _mottle(rng, size, 0.04, 0.025, 0.05)[..., None] * look.pad_rgb.astype(np.float32)
    tex = tex + noise_field(rng, 0.04, size)[..., None] * np.float32([0.012, -0.01, -0.004])
    tex *= (1.0 - 0.25 * _specks(rng, size, 1 / 900, 1.5))[..., None]
    marks = np.zeros(size, np.float32)
    for _ in range(int(rng.integers(4, 10))):
        c = tex_px(window, rng.uniform(-0.03, 0.03), INCISION_CENTRE_W_M + rng.uniform(-0.04, 0.04))
        cv2.circle(marks, (int(c[0]), int(c[1])), int(rng.integers(2, 5)), float(rng.uniform(0.2, 0.5)), -1, cv2.LINE_AA)
    tex = tex * (1.0 - cv2.GaussianBlur(marks, (0, 0), 1.5)[..., None] * np.float32([0.35, 0.55, 0.5]))
    tex = _marks(rng, window, tex, INCISION_HALF_LENGTH_M, np.array([0.10, 0.09, 0.13]), lips=0.06)
    return Surface(albedo=np.clip(tex, 0.0, 1.0).astype(np.float32))


def image_point_on_pad(camera: CameraModel, pad: Pad, uv: tuple[float, float]) -> np.ndarray:
    """Pad coordinates ``(s, w)`` where the ray through pixel ``uv`` meets the pad plane."""
    ray = np.array([(uv[0] - camera.cx) / camera.fx, (uv[1] - camera.cy) / camera.fy, 1.0])
    z = float(plane_ray_depth(ray, pad.normal_xyz, pad.offset_m))
    return pad.from_cam(ray * z)[:2]


def _disc(rng: np.random.Generator, camera: CameraModel, pad: Pad) -> tuple[np.ndarray, float]:
    """Centre ``(s, w)`` and radius of the round suture pad, framed as in JIGSAWS whatever the
    camera tilt: about three quarters of the frame width across, centred a little right of
    the frame centre, its far edge a quarter of the way down the frame (real frames' 4x4
    luminance grid: dark top row, bright pad in the centre and at the bottom)."""
    w, h = camera.size_wh
    u, top_v, width = w * rng.uniform(0.57, 0.61), h * rng.uniform(0.19, 0.23), w * rng.uniform(0.72, 0.78)
    v = 0.55 * h
    for _ in range(4):  # a few fixed-point steps: place the centre so that the far edge lands at top_v
        centre = image_point_on_pad(camera, pad, (u, v))
        probe = 0.01
        ends = [pad.to_cam(np.r_[centre + [sign * probe, 0.0], 0.0]) for sign in (-1.0, 1.0)]
        px_per_m = float(np.diff(camera.project(np.stack(ends))[:, 0])[0]) / (2 * probe)
        radius = width / (2.0 * px_per_m)
        far_v = float(camera.project(pad.to_cam(np.r_[centre + [0.0, radius], 0.0]))[1])
        v += top_v - far_v
    return centre, radius


def _jigsaws_pad(rng: np.random.Generator, look: Look, window: Window, camera: CameraModel, pad: Pad) -> Surface:
    """The JIGSAWS bench: a cream rubber disc with a raised, shaded, scalloped rim (its near
    wall visible), a thin red incision line and pink/red dots, on a dark bench."""
    size = _size(window)
    s, w = _grid_sw(window, size)
    centre, radius = _disc(rng, camera, pad)
    theta = np.arctan2(w - centre[1], s - centre[0])
    lobes, phase = int(rng.integers(14, 24)), float(rng.uniform(0, 2 * np.pi))
    edge = radius * (1.0 + 0.012 * np.cos(lobes * theta + phase))  # the scalloped outline
    depth = (edge - np.hypot(s - centre[0], w - centre[1])).astype(np.float32)  # metres inside the rim
    rim_m, wall_m = float(rng.uniform(0.004, 0.007)), float(rng.uniform(0.007, 0.013))
    wall = (depth < 0) & (depth > -wall_m * np.clip(-np.sin(theta), 0, 1))  # near side: its wall shows
    inside = np.clip(depth / (TEXEL_M * 1.5) + 0.5, 0.0, 1.0)
    cream = _mottle(rng, size, 0.07, 0.03, 0.03)[..., None] * look.pad_rgb.astype(np.float32)
    patches = noise_field(rng, 0.02, size)  # yellowed and whiter patches of old rubber
    cream[..., 1] *= 1.0 + 0.03 * patches
    cream[..., 2] *= 1.0 + 0.12 * patches
    cream *= (1.0 - 0.3 * _specks(rng, size, 1 / 2500, 1.2))[..., None]
    cream = _marks(rng, window, cream, 0.75 * INCISION_HALF_LENGTH_M, np.array([0.78, 0.22, 0.30]),
                   line_rgb=np.array([0.70, 0.10, 0.10]))
    bench_rgb = np.array([0.132, 0.134, 0.138]) * rng.uniform(0.85, 1.15)  # neutral under the warm light
    bench = _mottle(rng, size, 0.25, 0.15, 0.1)[..., None] * bench_rgb.astype(np.float32)
    tex = bench * (1.0 - inside[..., None]) + cream * inside[..., None]
    tex[wall] = look.pad_rgb.astype(np.float32) * 0.55
    # The rim: a rounded bump just inside the edge, lit from the light's side, and a dark
    # contact shadow on the bench just outside.
    bump = np.where((depth > 0) & (depth < rim_m), np.sin(np.pi * np.clip(depth / rim_m, 0, 1)), 0.0)
    gy, gx = np.gradient(bump.astype(np.float32))
    light_sw = pad.from_cam(look.light_cam_xyz)[:2] - centre
    light_dir = light_sw / max(float(np.hypot(*light_sw)), 1e-9)
    relief = 1.0 + 0.6 * (gx * light_dir[0] - gy * light_dir[1]) * (rim_m / TEXEL_M) / np.pi
    relief *= 1.0 - 0.55 * np.exp(-np.maximum(-depth, 0) / 0.002) * (depth < 0)
    relief *= 1.0 + 0.06 * bump
    return Surface(albedo=np.clip(tex, 0.0, 1.0).astype(np.float32),
                   relief=np.clip(relief, 0.2, 1.8).astype(np.float32), pad_alpha=inside)


def _tissue(rng: np.random.Generator, look: Look, window: Window, camera: CameraModel, pad: Pad) -> Surface:
    """Porcine tissue: red/pink mottling, darker vessels, yellowish fat, a wet surface whose
    highlights are many small specks (see ``wet``)."""
    size = _size(window)
    base = look.pad_rgb.astype(np.float32)
    mix = noise_field(rng, 0.02, size)[..., None]
    tex = base * _mottle(rng, size, 0.10, 0.06, 0.04)[..., None]
    tex = tex + np.clip(mix, 0, None) * np.float32([0.12, 0.10, 0.08]) - np.clip(-mix, 0, None) * np.float32([0.15, 0.08, 0.06])
    fat = np.clip((noise_field(rng, 0.015, size) - 1.3) * 1.2, 0, 0.6)[..., None]
    fat *= 0.6 + 0.4 * np.clip(noise_field(rng, 0.003, size)[..., None], -1, 1)
    tex = tex * (1.0 - fat) + fat * np.float32([0.80, 0.62, 0.45])
    vessels = np.zeros(size, np.float32)
    for _ in range(int(rng.integers(4, 10))):
        p = np.array([rng.uniform(0, size[1]), rng.uniform(0, size[0])])
        heading = rng.uniform(0, 2 * np.pi)
        pts = [p.copy()]
        for _ in range(40):
            heading += rng.normal(0, 0.25)
            p = p + 12.0 * np.array([np.cos(heading), np.sin(heading)])
            pts.append(p.copy())
        cv2.polylines(vessels, [np.round(np.array(pts)).astype(np.int32).reshape(-1, 1, 2)], False,
                      float(rng.uniform(0.25, 0.6)), int(rng.integers(3, 10)), cv2.LINE_AA)
    vessels = cv2.GaussianBlur(vessels, (0, 0), 2.5)[..., None]
    tex = tex * (1.0 - vessels) + vessels * np.float32([0.30, 0.04, 0.10])
    tex = _marks(rng, window, tex, 0.6 * INCISION_HALF_LENGTH_M, np.array([0.35, 0.05, 0.08]))
    patches = np.clip(noise_field(rng, 0.012, size) - 0.2, 0, 1)  # only some of the surface is wet
    wet = np.clip((noise_field(rng, 0.002, size) - 1.2) * 1.2, 0, 1) * patches
    return Surface(albedo=np.clip(tex, 0.0, 1.0).astype(np.float32), wet=wet.astype(np.float32))


def _board(rng: np.random.Generator, look: Look, window: Window, camera: CameraModel, pad: Pad) -> Surface:
    """A box trainer's floor (wood grain or a foam mat) with a rectangular skin pad on it."""
    size = _size(window)
    s, w = _grid_sw(window, size)
    if look.surface == "wood":
        warp = 0.004 * noise_field(rng, 0.03, size)
        grain = 0.5 + 0.5 * np.sin((w + warp) * rng.uniform(600, 1100) + 3.0 * noise_field(rng, 0.01, size))
        wood = np.array([0.62, 0.44, 0.26]) * rng.uniform(0.8, 1.1)
        floor = (0.8 + 0.25 * grain)[..., None] * wood.astype(np.float32)
    else:
        mat = np.array([[0.12, 0.30, 0.16], [0.25, 0.25, 0.26], [0.06, 0.06, 0.07]])[int(rng.integers(0, 3))]
        floor = _mottle(rng, size, 0.08, 0.05, 0.08)[..., None] * mat.astype(np.float32)
        floor *= (1.0 - 0.4 * _specks(rng, size, 1 / 400, 1.0))[..., None]
    half = np.array([rng.uniform(0.035, 0.05), rng.uniform(0.03, 0.045)])
    centre = np.array([rng.uniform(-0.006, 0.006), INCISION_CENTRE_W_M + rng.uniform(-0.006, 0.006)])
    inside = np.clip((np.minimum(half[0] - np.abs(s - centre[0]), half[1] - np.abs(w - centre[1])) / TEXEL_M) + 0.5, 0, 1)
    skin = _mottle(rng, size, 0.03, 0.02, 0.03)[..., None] * look.pad_rgb.astype(np.float32)
    skin = _marks(rng, window, skin, min(0.9 * half[1], INCISION_HALF_LENGTH_M), np.array([0.15, 0.12, 0.2]))
    tex = floor * (1.0 - inside[..., None]) + skin * inside[..., None]
    relief = 1.0 - 0.4 * np.exp(-np.maximum(-np.minimum(half[0] - np.abs(s - centre[0]),
                                                         half[1] - np.abs(w - centre[1])), 0) / 0.002) * (inside < 0.5)
    return Surface(albedo=np.clip(tex, 0.0, 1.0).astype(np.float32), relief=relief.astype(np.float32),
                   pad_alpha=inside.astype(np.float32))


SURFACES = {"pink_pad": _pink_pad, "jigsaws_pad": _jigsaws_pad, "tissue": _tissue, "wood": _board, "foam": _board}


def surface_texture(rng: np.random.Generator, look: Look, window: Window, camera: CameraModel, pad: Pad) -> Surface:
    """The :class:`Surface` of ``look.surface`` over ``window`` (see ``scene.visible_window``)."""
    return SURFACES[look.surface](rng, look, window, camera, pad)
