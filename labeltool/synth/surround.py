"""What surrounds the work in image space: bench clutter and the field of view.

- :func:`draw_clutter` paints the JIGSAWS bench's clutter into the albedo image (off the
  suture pad): an orange foam block at one side, grey cables and metal clamps along the top,
  dark robot parts in the top corners; it returns the clamps' specular glints as a separate
  layer, which flickers from frame to frame with the lighting.
- :func:`fov_mask` is the field of view: everything, black letterbox bars (a 16:9 da Vinci
  picture in a 4:3 frame) or a circular laparoscopic field with black outside it.
"""

from __future__ import annotations

import cv2
import numpy as np

_SHIFT = 4  # sub-pixel bits for cv2 drawing


def _pts(xy: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(xy) * (1 << _SHIFT)).astype(np.int32).reshape(-1, 1, 2)


def _bezier(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, n: int = 40) -> np.ndarray:
    u = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - u) ** 2 * p0 + 2 * (1 - u) * u * p1 + u * u * p2


def _paint(albedo: np.ndarray, free: np.ndarray, layer: np.ndarray, rgb: np.ndarray) -> None:
    """Blend colour ``rgb`` (scalar per pixel allowed) into ``albedo`` by coverage ``layer``, off the pad."""
    a = (layer * free)[..., None]
    albedo *= 1.0 - a
    albedo += a * rgb


def _foam_block(rng: np.random.Generator, albedo: np.ndarray, free: np.ndarray) -> None:
    h, w = free.shape
    left = rng.random() < 0.85  # the rig's block sits left of the pad; now and then on the right
    x_in, x_out = w * rng.uniform(0.12, 0.2), -0.08 * w
    y0, y1 = h * rng.uniform(0.40, 0.55), h * rng.uniform(1.0, 1.15)
    slant = w * rng.uniform(-0.04, 0.04)
    quad = np.array([[x_out, y0 - 0.05 * h], [x_in + slant, y0], [x_in - slant, y1], [x_out, y1]])
    if not left:
        quad[:, 0] = w - 1 - quad[:, 0]
    top = np.zeros((h, w), np.float32)
    cv2.fillConvexPoly(top, _pts(quad), 1.0, cv2.LINE_AA, _SHIFT)
    face = np.zeros((h, w), np.float32)  # the side facing the pad, in shade
    edge = quad[1:3].copy()
    inward = 1.0 if left else -1.0
    cv2.fillConvexPoly(face, _pts(np.r_[edge, edge[::-1] + [inward * w * 0.02, 0.0]]), 1.0, cv2.LINE_AA, _SHIFT)
    orange = np.array([0.85, 0.40, 0.10]) * rng.uniform(0.75, 1.1)
    speck = 1.0 + 0.12 * cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 1.0)
    _paint(albedo, free, top, orange.astype(np.float32) * speck[..., None])
    _paint(albedo, free, face, (orange * 0.45).astype(np.float32))


def _cable(rng: np.random.Generator, albedo: np.ndarray, free: np.ndarray) -> None:
    h, w = free.shape
    p0 = np.array([rng.uniform(-0.1, 1.1) * w, -20.0])
    p2 = np.array([rng.uniform(-0.1, 1.1) * w, rng.choice([-20.0, rng.uniform(0.0, 0.25) * h])])
    p1 = np.array([0.5 * (p0[0] + p2[0]) + rng.uniform(-0.2, 0.2) * w, rng.uniform(0.08, 0.30) * h])
    curve = _bezier(p0, p1, p2)
    thick = int(rng.integers(5, 15))
    grey = float(rng.uniform(0.16, 0.34))
    for width, level in ((thick, grey * 0.6), (max(2, thick * 2 // 3), grey), (max(1, thick // 4), grey * 1.7)):
        layer = np.zeros((h, w), np.float32)
        cv2.polylines(layer, [_pts(curve)], False, 1.0, width, cv2.LINE_AA, _SHIFT)
        _paint(albedo, free, layer, np.float32([level, level, level * 1.03]))


def _clamp(rng: np.random.Generator, albedo: np.ndarray, free: np.ndarray, glint: np.ndarray) -> None:
    h, w = free.shape
    centre = (float(rng.uniform(0.05, 0.95) * w), float(rng.uniform(0.02, 0.2) * h))
    size = (float(rng.uniform(30, 75)), float(rng.uniform(14, 30)))
    angle = float(rng.uniform(-40, 40))
    box = cv2.boxPoints((centre, size, angle))
    layer = np.zeros((h, w), np.float32)
    cv2.fillConvexPoly(layer, _pts(box), 1.0, cv2.LINE_AA, _SHIFT)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    across = ((xx - centre[0]) * -np.sin(np.deg2rad(angle)) + (yy - centre[1]) * np.cos(np.deg2rad(angle))) / (0.5 * size[1])
    metal = float(rng.uniform(0.40, 0.62)) * (0.65 + 0.35 * np.cos(np.clip(across, -1.5, 1.5) * 1.2))
    _paint(albedo, free, layer, metal[..., None].astype(np.float32))
    for _ in range(int(rng.integers(1, 4))):
        spot = np.zeros((h, w), np.float32)
        c = np.array(centre) + rng.uniform(-0.4, 0.4, 2) * np.array(size)
        cv2.ellipse(spot, (int(c[0]), int(c[1])), (int(rng.integers(2, 6)), int(rng.integers(1, 3))), angle, 0, 360,
                    float(rng.uniform(0.4, 0.9)), -1, cv2.LINE_AA)
        glint += cv2.GaussianBlur(spot, (0, 0), 1.0) * layer * free


def _robot_part(rng: np.random.Generator, albedo: np.ndarray, free: np.ndarray) -> None:
    h, w = free.shape
    x = float(rng.choice([rng.uniform(-0.05, 0.2), rng.uniform(0.8, 1.05)]) * w)
    centre = (int(x), int(rng.uniform(-0.05, 0.12) * h))
    axes = (int(rng.uniform(0.08, 0.2) * w), int(rng.uniform(0.06, 0.15) * h))
    layer = np.zeros((h, w), np.float32)
    cv2.ellipse(layer, centre, axes, float(rng.uniform(-30, 30)), 0, 360, 1.0, -1, cv2.LINE_AA)
    rim = np.zeros((h, w), np.float32)
    cv2.ellipse(rim, centre, axes, 0, 200, 340, 1.0, 2, cv2.LINE_AA)
    level = float(rng.uniform(0.06, 0.13))
    _paint(albedo, free, layer, np.float32([level, level, level * 1.05]))
    _paint(albedo, free, rim * layer, np.float32([level * 2.5] * 3))


def draw_clutter(rng: np.random.Generator, albedo: np.ndarray, pad_alpha: np.ndarray, pieces: int) -> np.ndarray:
    """Paint ``pieces`` clutter items into ``albedo`` ``(H, W, 3)`` (in place) off the pad.

    One foam block, then robot parts, cables and clamps. Returns the glint layer
    ``(H, W, 1)`` float32 (specular spots on the clamps, added after lighting).
    """
    free = np.clip(1.0 - pad_alpha, 0.0, 1.0).astype(np.float32)
    glint = np.zeros(free.shape, np.float32)
    _foam_block(rng, albedo, free)
    for i in range(max(pieces - 1, 0)):
        kind = ("robot", "cable", "clamp", "cable", "clamp")[i % 5] if i < 5 else str(rng.choice(["cable", "clamp"]))
        if kind == "robot":
            _robot_part(rng, albedo, free)
        elif kind == "cable":
            _cable(rng, albedo, free)
        else:
            _clamp(rng, albedo, free, glint)
    return glint[..., None]


def fov_mask(kind: str, size: float, centre_px: np.ndarray, size_wh: tuple[int, int]) -> np.ndarray:
    """``(H, W)`` float32: 1 inside the field of view, 0 outside (a 1-2 px soft edge).

    ``kind`` is ``full``, ``letterbox`` (``size`` = bar height / frame height) or ``circle``
    (``size`` = radius / frame width, ``centre_px`` the centre's offset from the frame centre).
    """
    w, h = size_wh
    if kind == "full":
        return np.ones((h, w), np.float32)
    if kind == "letterbox":
        bar = int(round(size * h))
        out = np.ones((h, w), np.float32)
        out[:bar] = 0.0
        out[h - bar:] = 0.0
        return out
    if kind == "circle":
        cx, cy = (w - 1) / 2.0 + float(centre_px[0]), (h - 1) / 2.0 + float(centre_px[1])
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r = np.hypot(xx - cx, yy - cy)
        return np.clip((size * w - r) / 1.5 + 0.5, 0.0, 1.0).astype(np.float32)
    raise ValueError(f"unknown field of view {kind!r}; choose full, letterbox or circle")
