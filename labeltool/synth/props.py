"""The needle and the thread: thin 3D curves (camera frame, metres) that move with the tools.

They are distractors for segmentation, never part of a tool mask. A held needle lies in the
plane across the jaws (perpendicular to the jaw axis) and is gripped between the jaws near
their tips; a free needle lies flat on the pad. The thread runs from the needle's swaged
tail down to the pad (through the last exit dot once a stitch is made) and on along the pad
out of the view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeltool.synth.scene import DOT_S_M, DOT_W_M, JAW_LENGTH_M, Pad, jaw_pivot

NEEDLE_RADIUS_M = 0.0085  # radius of the needle's circle
NEEDLE_WIRE_M = 0.00040  # radius of the needle's wire
THREAD_RADIUS_M = 0.00022
NEEDLE_ARC_RAD = (-1.05, 1.75)  # tail .. point, angle from the grasp point
_LIFT_M = 0.0003  # thin things on the pad sit this far above it


@dataclass(frozen=True)
class Polyline:
    """One thin curve: ``points_xyz`` ``(M, 3)`` camera frame, a wire radius, a colour."""

    points_xyz: np.ndarray
    radius_m: float
    rgb: np.ndarray  # (3,) or (M - 1, 3) per segment, linear RGB 0..1


@dataclass(frozen=True)
class ThreadLayout:
    """Per-trial thread constants in pad coordinates."""

    loose_end_sw: np.ndarray  # (2,) where the thread arrives from outside the view
    lying_sw: np.ndarray  # (M, 2) the loose thread lying on the pad, ending at loose_end_sw
    sag_sw: np.ndarray  # (2,) sideways sag of the hanging part
    rgb: np.ndarray


def sample_thread_layout(rng: np.random.Generator) -> ThreadLayout:
    """A long suture lying on the pad, arriving from outside the view.

    It comes in over the near edge (half the trials) or from one side, and meanders to its
    loose end near the incision, so that it often runs across the pad and under the tools.
    The colour here is the original violet; scene presets replace it.
    """
    end = np.array([rng.uniform(0.015, 0.04), rng.uniform(-0.055, -0.04)])
    side = rng.random()
    if side < 0.5:
        far = np.array([rng.uniform(0.0, 0.08), -0.12])
    else:
        far = np.array([0.14 if side < 0.75 else -0.14, rng.uniform(-0.08, 0.03)])
    u = np.linspace(0.0, 1.0, 30)[:, None]
    amp = rng.uniform(0.003, 0.012)
    wiggle = amp * np.sin(u * rng.uniform(6, 12) + rng.uniform(0, 6)) * np.array([[1.0, 0.4]])
    lying = far + u * (end - far) + wiggle * np.sin(np.pi * u)
    tint = rng.uniform(-0.03, 0.03)
    return ThreadLayout(
        loose_end_sw=end, lying_sw=lying, sag_sw=rng.normal(0.0, 0.005, 2),
        rgb=np.array([0.20 + tint, 0.12, 0.27 + tint]),
    )


def needle_points_held(tip_xyz: np.ndarray, rot: np.ndarray, grip_rad: float, n: int = 18,
                       jaw_length_m: float = JAW_LENGTH_M) -> np.ndarray:
    """``(n, 3)`` needle from tail to point when held by a tool with pose ``tip_xyz``, ``rot``."""
    x_dir, y_dir, z_dir = rot[:, 0], rot[:, 1], rot[:, 2]
    grasp = jaw_pivot(tip_xyz, rot, grip_rad, jaw_length_m) + 0.7 * jaw_length_m * z_dir
    centre = grasp + NEEDLE_RADIUS_M * x_dir
    phi = np.linspace(*NEEDLE_ARC_RAD, n)[:, None]
    return centre + NEEDLE_RADIUS_M * (-np.cos(phi) * x_dir + np.sin(phi) * y_dir)


def needle_points_on_pad(pad: Pad, centre_sw: tuple[float, float], angle_rad: float, n: int = 18) -> np.ndarray:
    """``(n, 3)`` needle lying flat on the pad, circle centre at ``centre_sw``."""
    phi = np.linspace(*NEEDLE_ARC_RAD, n) + angle_rad
    s = centre_sw[0] + NEEDLE_RADIUS_M * np.cos(phi)
    w = centre_sw[1] + NEEDLE_RADIUS_M * np.sin(phi)
    return pad.to_cam(np.stack([s, w, np.full_like(s, NEEDLE_WIRE_M + _LIFT_M)], axis=1))


def _needle_rgb(points_xyz: np.ndarray, light_xyz: np.ndarray) -> np.ndarray:
    """Silver with glints where the wire's tangent is perpendicular to the half vector."""
    tangent = np.diff(points_xyz, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    mid = 0.5 * (points_xyz[1:] + points_xyz[:-1])
    to_light = light_xyz - mid
    to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
    view = -mid / np.linalg.norm(mid, axis=1, keepdims=True)
    half = to_light + view
    half /= np.linalg.norm(half, axis=1, keepdims=True)
    glint = np.clip(1.0 - np.sum(tangent * half, axis=1) ** 2, 0.0, 1.0) ** 30
    base = 0.36 + 0.75 * glint
    return np.clip(np.stack([base * 1.0, base * 0.99, base * 0.96], axis=1), 0.0, 1.0)


def _bezier(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, n: int) -> np.ndarray:
    u = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - u) ** 2 * p0 + 2 * (1 - u) * u * p1 + u * u * p2


def thin_objects(needle_xyz: np.ndarray, passes: int, pad: Pad, layout: ThreadLayout,
                 light_xyz: np.ndarray) -> list[Polyline]:
    """The thin curves of one instant, drawn in this order (needle last, on top).

    Args:
        needle_xyz: ``(M, 3)`` needle points from tail to point, camera frame.
        passes: index of the last dot pair the needle was pulled through, -1 if none.
    """
    lying = pad.to_cam(np.c_[layout.lying_sw, np.full(len(layout.lying_sw), THREAD_RADIUS_M + _LIFT_M)])
    lines = [Polyline(lying, THREAD_RADIUS_M, layout.rgb)]
    if passes >= 0:
        anchor_sw = np.array([-DOT_S_M, DOT_W_M[passes]])
        entry_sw = np.array([DOT_S_M, DOT_W_M[passes]])
        u = np.linspace(0.0, 1.0, 10)[:, None]
        stitch_sw = layout.loose_end_sw + u * (entry_sw - layout.loose_end_sw)
        stitch = pad.to_cam(np.c_[stitch_sw, np.full(10, THREAD_RADIUS_M + _LIFT_M)])
        lines.append(Polyline(stitch, THREAD_RADIUS_M, layout.rgb))
    else:
        anchor_sw = layout.loose_end_sw
    tail = needle_xyz[0]
    anchor = pad.to_cam(np.r_[anchor_sw, THREAD_RADIUS_M + _LIFT_M])
    mid_sw = pad.from_cam(0.5 * (tail + anchor))[:2] + layout.sag_sw
    mid = pad.to_cam(np.r_[mid_sw, THREAD_RADIUS_M + _LIFT_M])
    lines.append(Polyline(_bezier(tail, mid, anchor, 26), THREAD_RADIUS_M, layout.rgb))
    lines.append(Polyline(needle_xyz, NEEDLE_WIRE_M, _needle_rgb(needle_xyz, light_xyz)))
    return lines
