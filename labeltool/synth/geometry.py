"""Small 3D geometry kernels for the synthetic scene: rotations and ray-capsule hits.

Everything is plain numpy in float64 and metres. Rays start at the camera centre (the
origin of the camera frame); a ray direction is a unit ``(3,)`` vector and the depth of a
hit is its camera ``z``.
"""

from __future__ import annotations

import numpy as np


def unit(v_xyz: np.ndarray) -> np.ndarray:
    """Normalise vectors along the last axis; ``(..., 3) -> (..., 3)``."""
    v = np.asarray(v_xyz, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("cannot normalise a zero-length vector")
    return v / n


def rotation_about_axis(axis_xyz: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues rotation: ``(3,)`` axis (any length > 0) and angle -> ``(3, 3)`` matrix."""
    k = unit(axis_xyz)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle_rad) * kx + (1.0 - np.cos(angle_rad)) * (kx @ kx)


def euler_zyx(yaw_rad: float, pitch_rad: float, roll_rad: float) -> np.ndarray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` as a ``(3, 3)`` matrix."""
    cz, sz = np.cos(yaw_rad), np.sin(yaw_rad)
    cy, sy = np.cos(pitch_rad), np.sin(pitch_rad)
    cx, sx = np.cos(roll_rad), np.sin(roll_rad)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ ry @ rx


def rotation_log(rot: np.ndarray) -> np.ndarray:
    """Axis-angle vector (radians) of rotation matrices; ``(..., 3, 3) -> (..., 3)``."""
    r = np.asarray(rot, dtype=np.float64)
    cos_a = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos_a)
    vee = np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        axis=-1,
    )
    sin_a = np.sin(angle)
    small = sin_a < 1e-9
    scale = np.where(small, 0.5, angle / (2.0 * np.where(small, 1.0, sin_a)))
    return vee * scale[..., None]


def tool_frames(approach_xyz: np.ndarray, reference_xyz: np.ndarray, roll_rad: np.ndarray) -> np.ndarray:
    """Tool rotations ``(N, 3, 3)`` with columns ``x`` (jaw-opening), ``y``, ``z`` (approach).

    Args:
        approach_xyz: ``(N, 3)`` jaw axes pointing from the wrist to the tip (any length).
        reference_xyz: ``(3,)`` direction that ``x`` leans to at zero roll (made
            perpendicular to ``z``; where an axis is almost parallel to it, the camera ``x``
            axis is used instead).
        roll_rad: ``(N,)`` roll about ``z``.
    """
    z = unit(approach_xyz)
    ref = np.asarray(reference_xyz, dtype=np.float64)
    ref = np.where((np.abs(z @ unit(ref)) > 0.98)[:, None], [1.0, 0.0, 0.0], ref)
    x0 = unit(ref - np.sum(z * ref, axis=1, keepdims=True) * z)
    y0 = np.cross(z, x0)
    roll = np.asarray(roll_rad, dtype=np.float64)[:, None]
    x = np.cos(roll) * x0 + np.sin(roll) * y0
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def ray_capsule_hits(
    rays_xyz: np.ndarray, a_xyz: np.ndarray, b_xyz: np.ndarray, radius_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intersect rays from the origin with a capsule (segment ``a``-``b`` swept by a sphere).

    Args:
        rays_xyz: ``(N, 3)`` unit ray directions in the camera frame (float32 or float64;
            the per-ray arithmetic uses that dtype).
        a_xyz, b_xyz: ``(3,)`` segment end points, metres, camera frame.
        radius_m: capsule radius in metres.

    Returns:
        ``(which, t, normal_xyz)`` for the ``K`` rays that hit in front of the camera:
        their indices into ``rays_xyz`` ``(K,)``, the distance along the ray to the first
        hit ``(K,)`` and the unit outward surface normal there ``(K, 3)``.
    """
    dtype = rays_xyz.dtype
    pa = np.asarray(a_xyz, dtype=np.float64)
    pb = np.asarray(b_xyz, dtype=np.float64)
    ba = pb - pa
    baba = float(ba @ ba)
    baoa = float(-(ba @ pa))
    oaoa = float(pa @ pa)
    r2 = radius_m * radius_m
    # Per-ray work runs in the rays' dtype (float32 halves the memory traffic); the
    # scalars stay float64, which keeps the cancellation-prone terms exact.
    bard = rays_xyz @ ba.astype(dtype)
    rdoa = -(rays_xyz @ pa.astype(dtype))
    qa = np.maximum(baba - bard * bard, 1e-18)
    qb = baba * rdoa - baoa * bard
    qc = baba * oaoa - baoa * baoa - r2 * baba
    h = qb * qb - qa * qc
    which = np.flatnonzero(h >= 0.0)
    rd = rays_xyz[which]
    bard, qa, qb = bard[which], qa[which], qb[which]
    t = (-qb - np.sqrt(h[which])) / qa
    y = baoa + t * bard
    body = (y > 0.0) & (y < baba)
    # Spherical caps for the rays that meet the infinite cylinder outside the segment.
    cap = np.flatnonzero(~body)
    pa_d, pb_d = pa.astype(dtype), pb.astype(dtype)
    centre = np.where((y[cap] <= 0.0)[:, None], pa_d, pb_d)
    bc = -np.einsum("ij,ij->i", rd[cap], centre)
    hc = bc * bc - (np.einsum("ij,ij->i", centre, centre) - r2)
    ok = hc > 0.0
    t[cap] = np.where(ok, -bc - np.sqrt(np.where(ok, hc, 0.0)), np.inf)
    keep = np.isfinite(t) & (t > 1e-6)
    which, rd, t, y, body = which[keep], rd[keep], t[keep], y[keep], body[keep]
    centres = pa_d + ba.astype(dtype) * (np.clip(y, 0.0, baba) / max(baba, 1e-18))[:, None]
    cap_centre = np.where((y <= 0.0)[:, None], pa_d, pb_d)
    centres = np.where(body[:, None], centres, cap_centre)
    normal = (rd * t[:, None] - centres) / radius_m
    return which, t, normal


def plane_ray_depth(rays_xyz: np.ndarray, normal_xyz: np.ndarray, offset_m: float) -> np.ndarray:
    """Camera ``z`` where rays through the origin meet the plane ``normal . X = offset``.

    ``rays_xyz`` may be any shape ``(..., 3)`` (need not be unit); returns ``(...)`` with
    ``inf`` where the ray is parallel to or points away from the plane.
    """
    denom = rays_xyz @ np.asarray(normal_xyz, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = offset_m / denom
    z = t * rays_xyz[..., 2]
    return np.where((t > 0) & np.isfinite(t), z, np.inf)
