"""The camera-to-world fit ``Xw = Xc · R + t`` (least squares, ``R`` a general 3×3).

As in the paper's regression: camera coordinates ``Xc`` (row vectors) of a tool's tip in
``N`` sampled frames are regressed on the kinematics ``Xw`` of the same frames, one fit per
tool, and the fitted ``R`` and ``t`` are applied to every other frame. ``R`` is not forced
to be a rotation, so the fit also absorbs a scale (relative depth, an unknown focal length)
and shear. Pure numpy; frame sampling is seeded and reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from labeltool.track3d.errors import EvaluationError

MIN_FIT_POINTS = 4  # 12 unknowns, 3 equations per point: 4 points in general position


class FitError(EvaluationError):
    """The fit cannot be made from the given points; the message says what to change."""


@dataclass(frozen=True)
class AffineFit:
    """``Xw = Xc @ R + t`` with ``R`` ``(3, 3)`` and ``t`` ``(3,)``; residual RMS in metres."""

    R: np.ndarray
    t: np.ndarray
    n_points: int
    residual_rms_m: float

    def apply(self, xc_xyz: np.ndarray) -> np.ndarray:
        """Camera coordinates ``(..., 3)`` → world coordinates ``(..., 3)``."""
        return np.asarray(xc_xyz, dtype=np.float64) @ self.R + self.t

    def invert(self, xw_xyz: np.ndarray) -> np.ndarray:
        """World coordinates ``(..., 3)`` → the camera coordinates that map onto them."""
        return (np.asarray(xw_xyz, dtype=np.float64) - self.t) @ np.linalg.inv(self.R)

    @property
    def camera_centre_xyz(self) -> np.ndarray:
        """Where ``Xc = 0`` lands: the camera centre when ``Xc`` is a metric camera frame."""
        return self.t.copy()

    def to_json(self) -> dict[str, Any]:
        return {
            "R": self.R.tolist(), "t": self.t.tolist(),
            "n_points": self.n_points, "residual_rms_m": self.residual_rms_m,
        }


def fit_affine(xc_xyz: np.ndarray, xw_xyz: np.ndarray) -> AffineFit:
    """Least-squares ``R`` (general 3×3) and ``t`` from matched ``(N, 3)`` points.

    Columns are centred and scaled before solving (pixel coordinates and depths differ by
    orders of magnitude), then the solution is mapped back. Raises :class:`FitError` for
    too few, non-finite or degenerate (e.g. collinear) points.
    """
    xc = np.asarray(xc_xyz, dtype=np.float64)
    xw = np.asarray(xw_xyz, dtype=np.float64)
    if xc.ndim != 2 or xc.shape[1] != 3 or xw.shape != xc.shape:
        raise FitError(f"fit points must be matched (N, 3) arrays, got {xc.shape} and {xw.shape}")
    if not (np.all(np.isfinite(xc)) and np.all(np.isfinite(xw))):
        raise FitError("fit points must be finite; drop frames without a tip or depth first")
    n = xc.shape[0]
    if n < MIN_FIT_POINTS:
        raise FitError(f"the fit needs at least {MIN_FIT_POINTS} points, got {n}; use more fit frames")
    mean = xc.mean(axis=0)
    spread = xc.std(axis=0)
    if np.any(spread <= 1e-12 * np.maximum(1.0, np.abs(mean))):
        raise FitError(
            "fit points do not vary along every camera axis (constant u, v or depth); "
            "the tool must move in the fit frames, or the depth backend returned a constant map"
        )
    z = (xc - mean) / spread
    design = np.hstack([z, np.ones((n, 1))])
    coef, _, rank, sv = np.linalg.lstsq(design, xw, rcond=None)
    if rank < 4 or sv[-1] < 1e-9 * sv[0]:
        raise FitError(
            "fit points are degenerate (collinear or coplanar in camera coordinates); "
            "sample more frames across the videos"
        )
    R = coef[:3] / spread[:, None]
    t = coef[3] - mean @ R
    resid = xc @ R + t - xw
    return AffineFit(R=R, t=t, n_points=n, residual_rms_m=float(np.sqrt(np.mean(np.square(resid)))))


def sample_fit_indices(
    n_eligible: int, n_fit: int, *, seed: int | tuple[int, ...], what: str = "frames"
) -> np.ndarray:
    """``n_fit`` distinct indices into ``range(n_eligible)``, drawn with ``seed``, sorted.

    Raises :class:`FitError` when more fit frames are asked for than exist, or when no
    frame would be left to evaluate.
    """
    if n_fit < MIN_FIT_POINTS:
        raise FitError(f"--fit-frames must be at least {MIN_FIT_POINTS}, got {n_fit}")
    if n_fit > n_eligible:
        raise FitError(
            f"--fit-frames {n_fit} but only {n_eligible} {what} exist; "
            f"pass --fit-frames {n_eligible - 1} or fewer"
        )
    if n_fit == n_eligible:
        raise FitError(
            f"--fit-frames {n_fit} uses all {n_eligible} {what}, leaving none to evaluate; "
            f"pass --fit-frames {n_eligible - 1} or fewer"
        )
    rng = np.random.default_rng(list(seed) if isinstance(seed, tuple) else seed)
    return np.sort(rng.choice(n_eligible, size=n_fit, replace=False))
