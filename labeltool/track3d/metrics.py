"""3D tracking metrics: regression errors and the TAPVid-3D point-tracking metrics.

Everything here is pure numpy on arrays the caller assembled; nothing reads files.

Regression metrics (the paper's Table 1) take matched predicted and ground-truth points
``(N, 3)`` in metres: MAE and RMSE jointly over x, y and z (all ``3N`` components pooled),
and the mean displacement error (Euclidean distance per point, averaged).

TAPVid-3D metrics follow that benchmark's definitions (tracks ``(n_tracks, n_frames)``):

- pixel thresholds ``{1, 2, 4, 8, 16}`` become 3D radii ``px * z / sqrt(fx * fy)`` with ``z``
  the ground-truth camera depth of each point;
- a point is *within* when its squared error is strictly below the squared radius;
- ``APD`` (pts within) = ``|within ∩ gt_visible| / |gt_visible|``;
- ``Jaccard`` = ``TP / (|gt_visible| + FP)`` with ``TP = within ∧ gt_visible ∧ pred_visible``
  and ``FP = pred_visible ∧ (gt_occluded ∨ ¬within)``;
- both averaged over the five thresholds (``average_pts_within_thresh`` = 3D-APD,
  ``average_jaccard`` = 3D-AJ); occlusion accuracy = how often predicted and ground-truth
  occlusion agree;
- scaling ``none`` uses predictions as they are, ``median`` multiplies them (about the
  camera centre ``origin_xyz``) by ``median |gt| / median |pred|`` over the points visible in
  both. The benchmark reports intrinsics scaled so the short image side is 256 px; use
  :func:`intrinsics_for_short_side` for that (the metric itself uses ``fx, fy`` as given).

A predicted position of ``nan`` (no prediction) is never within any radius.
"""

from __future__ import annotations

from typing import Any

import numpy as np

THRESHOLDS_PX: tuple[int, ...] = (1, 2, 4, 8, 16)
SCALINGS: tuple[str, ...] = ("none", "median")
SHORT_SIDE_PX = 256


def _points(name: str, xyz: np.ndarray) -> np.ndarray:
    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {a.shape}")
    return a


def regression_errors(pred_xyz: np.ndarray, gt_xyz: np.ndarray) -> dict[str, float]:
    """MAE and RMSE jointly over x, y, z, and mean displacement, for ``(N, 3)`` points.

    Returns ``{"mae_m", "rmse_m", "displacement_m", "n_points"}``; the errors are ``nan``
    when ``N == 0``. Rows with a ``nan`` in either array are an error (filter them first).
    """
    pred = _points("pred_xyz", pred_xyz)
    gt = _points("gt_xyz", gt_xyz)
    if pred.shape != gt.shape:
        raise ValueError(f"pred_xyz {pred.shape} and gt_xyz {gt.shape} must have the same shape")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(gt))):
        raise ValueError("points must be finite; drop frames without a prediction before scoring")
    n = pred.shape[0]
    if n == 0:
        return {"mae_m": float("nan"), "rmse_m": float("nan"), "displacement_m": float("nan"), "n_points": 0}
    err = pred - gt
    return {
        "mae_m": float(np.mean(np.abs(err))),
        "rmse_m": float(np.sqrt(np.mean(np.square(err)))),
        "displacement_m": float(np.mean(np.linalg.norm(err, axis=1))),
        "n_points": int(n),
    }


def intrinsics_for_short_side(
    fx: float, fy: float, size_wh: tuple[int, int], short_side_px: int = SHORT_SIDE_PX
) -> tuple[float, float]:
    """``(fx, fy)`` of the image resized so its short side is ``short_side_px`` (TAPVid-3D)."""
    w, h = size_wh
    if w <= 0 or h <= 0:
        raise ValueError(f"size_wh must be positive, got {size_wh}")
    s = short_side_px / min(w, h)
    return fx * s, fy * s


def _tracks(name: str, a: np.ndarray, shape: tuple[int, ...] | None, dims: int) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != dims:
        want = "(n_tracks, n_frames, 3)" if dims == 3 else "(n_tracks, n_frames)"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if shape is not None and arr.shape[:2] != shape:
        raise ValueError(f"{name} has shape {arr.shape} but the ground truth tracks are {shape}")
    return arr


def tapvid3d_metrics(
    *,
    gt_xyz: np.ndarray,
    pred_xyz: np.ndarray,
    gt_visible: np.ndarray,
    pred_visible: np.ndarray,
    fx: float,
    fy: float,
    depth_z: np.ndarray | None = None,
    evaluate: np.ndarray | None = None,
    scaling: str = "none",
    origin_xyz: np.ndarray | None = None,
) -> dict[str, Any]:
    """TAPVid-3D metrics of one video (all tracks pooled).

    Args:
        gt_xyz, pred_xyz: ``(n_tracks, n_frames, 3)`` metres in one frame of reference
            (camera or world; distances are what count). ``nan`` predictions are misses.
        gt_visible, pred_visible: ``(n_tracks, n_frames)`` bool.
        fx, fy: focal lengths in pixels for the threshold radii, used as given.
        depth_z: ``(n_tracks, n_frames)`` ground-truth camera depth in metres for the radii;
            defaults to ``gt_xyz[..., 2]`` (ground truth in camera coordinates).
        evaluate: ``(n_tracks, n_frames)`` bool, the points that count (default all).
        scaling: ``"none"`` or ``"median"``.
        origin_xyz: ``(3,)`` or ``(n_tracks, n_frames, 3)`` camera centre that median
            scaling scales about (default the coordinate origin, i.e. camera coordinates).

    Returns:
        ``occlusion_accuracy``, ``pts_within_{px}``, ``jaccard_{px}``,
        ``average_pts_within_thresh`` (APD), ``average_jaccard`` (AJ) as floats in ``[0, 1]``
        (``nan`` when no ground-truth point is visible), plus ``scale_factor`` and counts.
    """
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {SCALINGS}, got {scaling!r}")
    if not (fx > 0 and fy > 0):
        raise ValueError(f"fx and fy must be positive focal lengths in pixels, got {fx}, {fy}")
    gt = _tracks("gt_xyz", gt_xyz, None, 3).astype(np.float64)
    shape = gt.shape[:2]
    pred = _tracks("pred_xyz", pred_xyz, shape, 3).astype(np.float64)
    vis = _tracks("gt_visible", gt_visible, shape, 2).astype(bool)
    pvis = _tracks("pred_visible", pred_visible, shape, 2).astype(bool)
    weight = np.ones(shape, bool) if evaluate is None else _tracks("evaluate", evaluate, shape, 2).astype(bool)
    z = gt[..., 2] if depth_z is None else _tracks("depth_z", depth_z, shape, 2).astype(np.float64)
    origin = np.zeros(3) if origin_xyz is None else np.asarray(origin_xyz, dtype=np.float64)
    if gt.shape[-1] != 3 or pred.shape[-1] != 3:
        raise ValueError("gt_xyz and pred_xyz must end in 3 coordinates (x, y, z)")
    if np.any(weight & vis & ~(np.isfinite(z) & (z > 0))):
        raise ValueError("depth_z must be a positive camera depth at every visible ground-truth point")

    scale = 1.0
    if scaling == "median":
        both = weight & vis & pvis & np.all(np.isfinite(pred), axis=-1)
        if not np.any(both):
            raise ValueError("median scaling needs a point visible in both prediction and ground truth")
        gt_norm = np.linalg.norm((gt - origin)[both], axis=-1)
        pred_norm = np.linalg.norm((pred - origin)[both], axis=-1)
        scale = float(np.median(gt_norm) / max(float(np.median(pred_norm)), 1e-12))
        pred = origin + (pred - origin) * scale

    n_eval = int(weight.sum())
    occ_acc = float(np.sum((vis == pvis) & weight) / n_eval) if n_eval else float("nan")
    n_visible = int(np.sum(vis & weight))
    multiplier = z / np.sqrt(fx * fy)
    sq_err = np.sum(np.square(pred - gt), axis=-1)  # nan where no prediction
    out: dict[str, Any] = {"occlusion_accuracy": occ_acc}
    fracs, jaccards = [], []
    for px in THRESHOLDS_PX:
        radius = px * multiplier
        with np.errstate(invalid="ignore"):
            within = sq_err < np.square(radius)  # nan compares False: a miss
        correct = within & vis
        tp = int(np.sum(correct & pvis & weight))
        fp = int(np.sum(pvis & (~vis | ~within) & weight))
        frac = np.sum(correct & weight) / n_visible if n_visible else float("nan")
        jac = tp / (n_visible + fp) if n_visible + fp else float("nan")
        out[f"pts_within_{px}"] = float(frac)
        out[f"jaccard_{px}"] = float(jac)
        fracs.append(float(frac))
        jaccards.append(float(jac))
    out["average_pts_within_thresh"] = float(np.mean(fracs))
    out["average_jaccard"] = float(np.mean(jaccards))
    out["scale_factor"] = scale
    out["n_points"] = n_eval
    out["n_gt_visible"] = n_visible
    return out


def mean_over_videos(per_video: list[dict[str, Any]]) -> dict[str, float]:
    """The benchmark figure: the plain mean of each metric over videos (``nan`` skipped)."""
    keys = [k for k in (per_video[0] if per_video else {}) if k not in ("n_points", "n_gt_visible")]
    out: dict[str, float] = {}
    for k in keys:
        vals = np.array([float(v[k]) for v in per_video], dtype=np.float64)
        out[k] = float(np.nanmean(vals)) if np.any(np.isfinite(vals)) else float("nan")
    out["n_points"] = int(sum(v.get("n_points", 0) for v in per_video))
    out["n_gt_visible"] = int(sum(v.get("n_gt_visible", 0) for v in per_video))
    out["n_videos"] = len(per_video)
    return out
