"""Build a video's static scene: geometry from one random stream, appearance from another.

:func:`build_scene` draws the surface plane and the tool ports (geometry, the same for
every preset of a seed), takes the :class:`~labeltool.synth.presets.Look` drawn for the
trial, and precomputes what every frame reuses: pixel rays, the plane's depth, the lit
background (surface texture warped into the image, clutter, rim relief, wet highlights,
light fall-off and white balance), the vignette, the field of view and the clutter glints.
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from labeltool.synth.camera import CameraModel
from labeltool.synth.geometry import plane_ray_depth, unit
from labeltool.synth.presets import Look
from labeltool.synth.scene import (
    TOOL_SHAPES,
    Pad,
    Scene,
    pad_homography,
    sample_pad,
    sample_ports,
    visible_window,
)
from labeltool.synth.surfaces import surface_texture
from labeltool.synth.surround import draw_clutter, fov_mask


def _warp(tex: np.ndarray, homography: np.ndarray, size_wh: tuple[int, int]) -> np.ndarray:
    return cv2.warpPerspective(tex, homography, size_wh, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)


def _lighting(camera: CameraModel, scene_pad: Pad, look: Look, rays: np.ndarray,
              pad_depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel direct light on the plane (Lambert with inverse-square fall-off) and the
    specular lobe's ``n . h``; both ``(H*W,)``."""
    z = pad_depth / rays[:, 2]
    pts = rays * z[:, None]
    to_light = look.light_cam_xyz - pts
    dist = np.linalg.norm(to_light, axis=1)
    l_dir = to_light / dist[:, None]
    cos_i = np.clip(l_dir @ scene_pad.normal_xyz, 0.0, 1.0)
    fall = (float(np.linalg.norm(look.light_cam_xyz - scene_pad.origin_xyz)) / dist) ** 2
    half = unit(l_dir - rays)
    return cos_i * fall, np.clip(half @ scene_pad.normal_xyz, 0.0, 1.0)


def _vignette(camera: CameraModel, strength: float) -> np.ndarray:
    w, h = camera.size_wh
    sw, sh = max(w // 8, 2), max(h // 8, 2)
    u, v = np.meshgrid(np.linspace(0, w - 1, sw), np.linspace(0, h - 1, sh))
    r2 = ((u - camera.cx) / (0.5 * w)) ** 2 + ((v - camera.cy) / (0.5 * w)) ** 2
    return (1.0 - strength * r2 ** 1.1).clip(0.3 * (1.0 - strength) + 0.05, 1.0)[..., None].astype(np.float32)


def build_scene(camera: CameraModel, rng: np.random.Generator, look: Look, look_rng: np.random.Generator) -> Scene:
    """The static scene of one video.

    Args:
        rng: the geometry stream (plane, ports): the same draws whatever the preset.
        look: the trial's appearance; ``look_rng`` draws its textures and clutter.
    """
    pad = sample_pad(rng)
    ports = sample_ports(rng, pad)
    w, h = camera.size_wh
    rays = camera.pixel_rays()
    pad_depth = plane_ray_depth(rays, pad.normal_xyz, pad.offset_m).astype(np.float32)
    rays = rays.astype(np.float32)
    if not np.all(np.isfinite(pad_depth)):
        raise ValueError("the pad does not fill the view; the sampled camera looks past it")
    window = visible_window(camera, pad)
    surface = surface_texture(look_rng, look, window, camera, pad)
    homography = pad_homography(camera, pad, window)
    albedo = _warp(surface.albedo, homography, (w, h))
    glint = None
    if look.clutter:
        pad_alpha = _warp(surface.pad_alpha, homography, (w, h)) if surface.pad_alpha is not None else np.zeros((h, w))
        glint = draw_clutter(look_rng, albedo, pad_alpha, look.clutter)
    direct, n_dot_h = _lighting(camera, pad, look, rays, pad_depth)
    lit = (look.ambient + 0.78 * direct).reshape(h, w, 1).astype(np.float32)
    if surface.relief is not None:
        lit *= _warp(surface.relief, homography, (w, h))[..., None]
    light = (look.exposure * look.light_rgb).astype(np.float32)
    sheen = (0.07 * n_dot_h ** 24).reshape(h, w, 1).astype(np.float32)
    background = albedo * lit * light + sheen * light
    if look.auto_exposure > 0 and surface.pad_alpha is not None:
        # The camera's auto-exposure holds the work surface at a set brightness.
        on_pad = _warp(surface.pad_alpha, homography, (w, h)) > 0.5
        level = float(np.median(background[on_pad] @ np.float32([0.299, 0.587, 0.114]))) if on_pad.any() else 0.0
        if level > 0:
            gain = look.auto_exposure / level
            background *= gain
            look = replace(look, exposure=look.exposure * gain)
            light = light * gain
    if surface.wet is not None:
        # Wet tissue: speckled highlights, strongest near the light's mirror direction.
        lobe = (0.15 + 0.85 * n_dot_h ** 6).reshape(h, w).astype(np.float32)
        background += (1.6 * _warp(surface.wet, homography, (w, h)) * lobe)[..., None] * light
    return Scene(
        camera=camera, pad=pad, look=look, ports_cam_xyz=ports,
        tool_shapes=(TOOL_SHAPES[look.jaws[0]], TOOL_SHAPES[look.jaws[1]]), rays=rays, pad_depth=pad_depth,
        background=background.astype(np.float32), vignette_small=_vignette(camera, look.vignette),
        fov=fov_mask(look.fov, look.fov_size, look.fov_centre_px, (w, h)), glint=glint,
    )
