"""Rasterise one instant of the scene: instrument z-buffer and shading, needle and thread,
and the tools' shadows (the camera effects are in :mod:`labeltool.synth.sensor`).

Per-pixel buffers are flat ``(H * W,)`` arrays in row-major order. Colours are linear RGB
in 0..1 until :func:`labeltool.synth.sensor.finish_frame` turns them into a ``(H, W, 3)``
uint8 BGR image.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from labeltool.synth.camera import CameraModel
from labeltool.synth.geometry import ray_capsule_hits
from labeltool.synth.props import Polyline
from labeltool.synth.scene import PART_NAMES, Scene

PARTS = len(PART_NAMES)
# Materials per capsule part (see scene.PART_NAMES): name, diffuse, specular, shininess,
# environment reflection.
_MATERIALS = (
    ("shaft", 0.55, 1.00, 38.0, 0.55),
    ("clevis", 0.70, 0.45, 18.0, 0.20),
    ("jaw", 0.60, 1.00, 30.0, 0.45),
    ("jaw", 0.60, 1.00, 30.0, 0.45),
    ("jaw", 0.60, 1.00, 30.0, 0.45),
    ("jaw", 0.60, 1.00, 30.0, 0.45),
)
SILHOUETTE_MARGIN = 1.15  # hull radius over r f / z; perspective widens off-axis spheres
_THIN_MIN_VISIBLE = 0.5  # thin-object coverage above which a tool pixel stops being "visible"


@dataclass
class ZBuffer:
    """Nearest surface per pixel: ``z`` camera depth (pad where no tool), ``owner``
    ``-1`` for the pad else ``PARTS * tool + part``, ``rgb`` shaded colour where owned."""

    z: np.ndarray  # (H*W,) float32 metres
    owner: np.ndarray  # (H*W,) int8
    rgb: np.ndarray | None  # (H*W, 3) float32, or None when shading was not asked for


def _capsule_candidates(cam: CameraModel, a_xyz: np.ndarray, b_xyz: np.ndarray, radius_m: float) -> np.ndarray:
    """Flat indices of the pixels that may see the capsule (a conservative hull)."""
    w, h = cam.size_wh
    ring = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    pts = []
    for centre in (a_xyz, b_xyz):
        z = float(centre[2])
        uv = cam.project(centre)
        r_px = SILHOUETTE_MARGIN * radius_m * cam.fx / z + 1.5
        pts.append(uv + r_px * np.stack([np.cos(ring), np.sin(ring)], axis=1))
    pts = np.concatenate(pts)
    x0, y0 = np.floor(pts.min(axis=0)).astype(int)
    x1, y1 = np.ceil(pts.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
    if x1 < x0 or y1 < y0:
        return np.empty(0, dtype=np.int64)
    local = np.zeros((y1 - y0 + 1, x1 - x0 + 1), np.uint8)
    hull = cv2.convexHull(np.round(pts - [x0, y0]).astype(np.int32))
    cv2.fillConvexPoly(local, hull, 1)
    ys, xs = np.nonzero(local)
    return (ys + y0).astype(np.int64) * w + (xs + x0)


def _shade(scene: Scene, part: int, tool: int, rays: np.ndarray, t: np.ndarray, normal: np.ndarray,
           axis_xyz: np.ndarray) -> np.ndarray:
    """Brushed-metal shading of one capsule's pixels; ``(N, 3)`` float32 linear RGB.

    Lambert with light fall-off, an anisotropic highlight (a bright stripe along the part's
    ``axis_xyz``, as on a brushed cylinder), a broad isotropic lobe, dark grazing edges and a
    pad-tinted environment reflection on the side facing the pad.
    """
    look = scene.look
    _, kd, ks, shin, kenv = _MATERIALS[part]
    albedo = look.part_rgb[part] * (1.0 + 0.04 * tool) if part == 0 else look.part_rgb[part]
    rays = rays.astype(np.float32)
    normal = normal.astype(np.float32)
    p = rays * t.astype(np.float32)[:, None]
    to_light = look.light_cam_xyz.astype(np.float32) - p
    dist = np.sqrt(np.einsum("ij,ij->i", to_light, to_light))
    to_light /= dist[:, None]
    fall = np.clip((look.light_distance_m / dist) ** 2, 0.6, 1.8)
    n_dot_l = np.clip(np.einsum("ij,ij->i", normal, to_light), 0.0, 1.0)
    half = to_light - rays
    half /= np.sqrt(np.einsum("ij,ij->i", half, half))[:, None]
    n_dot_h = np.clip(np.einsum("ij,ij->i", normal, half), 0.0, 1.0)
    axis = axis_xyz.astype(np.float32)
    h_along = half @ axis
    h_perp_len = np.sqrt(np.clip(1.0 - h_along * h_along, 1e-6, 1.0))
    n_dot_hp = np.clip((n_dot_h - (normal @ axis) * h_along) / h_perp_len, 0.0, 1.0)
    gloss = look.shaft_gloss if part == 0 else 1.0  # black shafts: a narrow stripe, little reflection
    spec = ks * (n_dot_hp ** shin * (0.45 + 0.55 * h_perp_len ** 8) * (0.55 + 0.45 * gloss)
                 + 0.2 * gloss * n_dot_h ** (0.2 * shin))
    n_dot_v = np.clip(-np.einsum("ij,ij->i", rays, normal), 0.0, 1.0)
    refl_down = np.clip(-((rays + 2.0 * n_dot_v[:, None] * normal) @ scene.pad.normal_xyz.astype(np.float32)), 0, 1)
    env = kenv * gloss * (refl_down[:, None] * (0.45 * look.pad_rgb).astype(np.float32) + (1.0 - refl_down[:, None]) * 0.06)
    diffuse = (0.10 + kd * n_dot_l * fall) * (0.35 + 0.65 * n_dot_v)
    rgb = diffuse[:, None] * albedo.astype(np.float32) + (spec * fall)[:, None] + env
    return (rgb * (look.exposure * look.light_rgb).astype(np.float32)).astype(np.float32)


def zbuffer(camera: CameraModel, rays: np.ndarray, pad_depth: np.ndarray, capsules: np.ndarray,
            scene: Scene | None = None) -> ZBuffer:
    """Depth-test both instruments against each other and the pad.

    Args:
        camera: the camera; ``rays`` ``(H*W, 3)`` float32 unit pixel rays
            (``camera.pixel_rays().astype(np.float32)``; the same dtype gives the same depths).
        pad_depth: ``(H*W,)`` float32 camera z of the pad (the surface behind everything).
        capsules: ``(2, PARTS, 7)`` per tool and part ``[a_xyz, b_xyz, radius]`` (camera frame).
        scene: when given, also shade every tool pixel with the scene's light and colours.
    """
    z = pad_depth.copy()
    owner = np.full(z.shape, -1, dtype=np.int8)
    rgb = np.empty((z.size, 3), np.float32) if scene is not None else None
    for tool in range(capsules.shape[0]):
        for part in range(capsules.shape[1]):
            a, b, r = capsules[tool, part, :3], capsules[tool, part, 3:6], float(capsules[tool, part, 6])
            idx = _capsule_candidates(camera, a, b, r)
            if idx.size == 0:
                continue
            cand = rays[idx]
            which, t, normal = ray_capsule_hits(cand, a, b, r)
            if which.size == 0:
                continue
            hit_idx = idx[which]
            sub = cand[which]
            depth = t * sub[:, 2]
            near = depth < z[hit_idx]
            if not np.any(near):
                continue
            hit = hit_idx[near]
            z[hit] = depth[near]
            owner[hit] = PARTS * tool + part
            if rgb is not None:
                axis = (b - a) / max(float(np.linalg.norm(b - a)), 1e-12)
                rgb[hit] = _shade(scene, part, tool, sub[near], t[near], normal[near], axis)
    return ZBuffer(z=z, owner=owner, rgb=rgb)


def tool_zbuffer(scene: Scene, capsules: np.ndarray) -> ZBuffer:
    """:func:`zbuffer` with shading, for rendering a frame of ``scene``."""
    return zbuffer(scene.camera, scene.rays, scene.pad_depth, capsules, scene=scene)


def draw_thin(scene: Scene, lines: list[Polyline], zbuf: ZBuffer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rasterise the needle and thread with depth test against ``zbuf``.

    Returns ``(idx, alpha, rgb)``: flat pixel indices ``(K,)``, coverage ``(K,)`` in 0..1
    after the depth test, and colour ``(K, 3)`` float32.
    """
    cam = scene.camera
    w, h = cam.size_wh
    uvs = [cam.project(line.points_xyz) for line in lines]
    allpts = np.concatenate(uvs)
    allpts = allpts[np.all(np.isfinite(allpts), axis=1)]
    if allpts.size == 0:
        return np.empty(0, np.int64), np.empty(0, np.float32), np.empty((0, 3), np.float32)
    x0, y0 = np.maximum(np.floor(allpts.min(axis=0)).astype(int) - 4, 0)
    x1, y1 = np.minimum(np.ceil(allpts.max(axis=0)).astype(int) + 4, [w - 1, h - 1])
    if x1 < x0 or y1 < y0:
        return np.empty(0, np.int64), np.empty(0, np.float32), np.empty((0, 3), np.float32)
    shape = (y1 - y0 + 1, x1 - x0 + 1)
    cov = np.zeros(shape, np.uint8)
    zc = np.full(shape, np.inf, np.float32)
    col = np.zeros(shape + (3,), np.float32)
    shift = 16  # sub-pixel precision bits for cv2 drawing
    for line, uv in zip(lines, uvs):
        if not np.all(np.isfinite(uv)):
            continue
        # Clip far off-screen points so the fixed-point coordinates stay within int32.
        q = np.round((np.clip(uv, -20000, 20000) - [x0, y0]) * (1 << shift)).astype(np.int64)
        zmid = 0.5 * (line.points_xyz[1:, 2] + line.points_xyz[:-1, 2])
        thick = max(1, int(round(2.0 * line.radius_m * cam.fx / float(np.median(zmid)))))
        per_seg = np.ndim(line.rgb) == 2
        cv2.polylines(cov, [q.reshape(-1, 1, 2).astype(np.int32)], False, 255, thick, cv2.LINE_AA, shift)
        if not per_seg:
            cv2.polylines(col, [q.reshape(-1, 1, 2).astype(np.int32)], False, tuple(float(c) for c in line.rgb),
                          thick + 2, cv2.LINE_8, shift)
        for k in range(len(q) - 1):
            p0, p1 = tuple(int(v) for v in q[k]), tuple(int(v) for v in q[k + 1])
            cv2.line(zc, p0, p1, float(zmid[k]), thick + 2, cv2.LINE_8, shift)
            if per_seg:
                cv2.line(col, p0, p1, tuple(float(c) for c in line.rgb[k]), thick + 2, cv2.LINE_8, shift)
    ys, xs = np.nonzero(cov)
    idx = (ys + y0).astype(np.int64) * w + (xs + x0)
    # The pad is tilted, so a segment's single depth can dip behind it: allow a margin there.
    tol = np.where(zbuf.owner[idx] < 0, 0.0015, -0.0001)
    in_front = zc[ys, xs] < zbuf.z[idx] + tol
    alpha = cov[ys, xs].astype(np.float32) / 255.0
    keep = in_front & (alpha > 0)
    return idx[keep], alpha[keep], col[ys[keep], xs[keep]]


def tool_masks(zbuf: ZBuffer, thin_idx: np.ndarray, thin_alpha: np.ndarray, n_tools: int = 2) -> np.ndarray:
    """``(n_tools, H*W)`` bool: pixels where each tool is the visible surface."""
    owner = zbuf.owner.copy()
    owner[thin_idx[thin_alpha > _THIN_MIN_VISIBLE]] = -1
    tool = np.where(owner >= 0, owner // PARTS, -1)
    return np.stack([tool == k for k in range(n_tools)])


def accumulate(acc_a: np.ndarray, acc_rgb: np.ndarray, weight: float, zbuf: ZBuffer,
               thin: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    """Add one instant's foreground layer (tools, then needle/thread over them), premultiplied.

    ``acc_a`` ``(H*W,)`` and ``acc_rgb`` ``(H*W, 3)`` are updated in place; ``zbuf`` must be
    shaded (:func:`tool_zbuffer`) and ``thin`` is :func:`draw_thin` output for it.
    """
    idx = np.flatnonzero(zbuf.owner >= 0)
    acc_a[idx] += weight
    acc_rgb[idx] += weight * zbuf.rgb[idx]
    t_idx, t_alpha, t_rgb = thin
    if t_idx.size:
        base_a = (zbuf.owner[t_idx] >= 0).astype(np.float32)
        base_rgb = np.where(base_a[:, None] > 0, zbuf.rgb[t_idx], 0.0)
        acc_a[t_idx] += weight * t_alpha * (1.0 - base_a)
        acc_rgb[t_idx] += weight * t_alpha[:, None] * (t_rgb - base_rgb)


def shadow_map(scene: Scene, capsules: np.ndarray, fade_m: float = 0.045) -> np.ndarray:
    """Soft shadow of the instruments on the pad, ``(H, W, 1)`` float32 in 0..1.

    Each capsule is cut into pieces that are cast from the point light onto the pad plane
    and drawn at quarter resolution with a darkness that fades with the piece's height
    above the pad (``fade_m``), then blurred.
    """
    cam = scene.camera
    w, h = cam.size_wh
    scale = 4
    canvas = np.zeros((h // scale + 1, w // scale + 1), np.float32)
    light = scene.look.light_cam_xyz
    n, d = scene.pad.normal_xyz, scene.pad.offset_m
    light_h = float(n @ light - d)
    for tool_caps in capsules:
        for part, cap in enumerate(tool_caps):
            a, b, r = cap[:3], cap[3:6], float(cap[6])
            u = np.linspace(0.0, 1.0, 9 if part == 0 else 2)[:, None]
            pts = a + u * (b - a)
            height = pts @ n - d
            keep = height < min(fade_m, 0.6 * light_h)
            if keep.sum() < 2:
                continue
            pts, height = pts[keep], height[keep]
            k = light_h / (light_h - height)
            on_pad = light + (pts - light) * k[:, None]
            uv = cam.project(on_pad) / scale
            rad = r * k * cam.fx / on_pad[:, 2] / scale
            if not np.all(np.isfinite(uv)):
                continue
            for i in range(len(uv) - 1):
                along = uv[i + 1] - uv[i]
                length = float(np.hypot(*along))
                perp = np.array([-along[1], along[0]]) / length if length > 1e-6 else np.array([0.0, 1.0])
                quad = np.array([uv[i] + rad[i] * perp, uv[i + 1] + rad[i + 1] * perp,
                                 uv[i + 1] - rad[i + 1] * perp, uv[i] - rad[i] * perp])
                dark = float(1.0 - 0.5 * (height[i] + height[i + 1]) / fade_m)
                poly = np.round(np.clip(quad, -1e4, 1e4) * 16).astype(np.int32)
                cv2.fillConvexPoly(canvas, poly, dark, cv2.LINE_AA, 4)
    canvas = cv2.GaussianBlur(canvas, (0, 0), 2.0)
    return cv2.resize(canvas, (w, h), interpolation=cv2.INTER_LINEAR)[:h, :w, None].clip(0.0, 1.0)
