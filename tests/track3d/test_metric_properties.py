"""Property-based checks of the 3D metrics and the R|t fit (hypothesis, derandomized).

Complements tests/track3d/test_metrics.py (perfect tracks, rigid motion, track order,
Jaccard ≤ APD): here frame order, bounds, the MAE / displacement / RMSE chain, scaling,
monotonicity in the error, median scaling, and the fit recovering random transforms.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from labeltool.track3d.fit import MIN_FIT_POINTS, fit_affine, sample_fit_indices
from labeltool.track3d.metrics import THRESHOLDS_PX, regression_errors, tapvid3d_metrics

PROPERTY = settings(derandomize=True, deadline=None, max_examples=80)
FX, FY = 520.0, 510.0
FRACTIONS = [f"pts_within_{px}" for px in THRESHOLDS_PX] + [f"jaccard_{px}" for px in THRESHOLDS_PX] + [
    "average_pts_within_thresh", "average_jaccard", "occlusion_accuracy"]


@st.composite
def tracks(draw, max_tracks: int = 3, max_frames: int = 12) -> dict[str, np.ndarray]:
    """Ground truth 10-20 cm in front of the camera, errors up to 2 cm, random visibility."""
    n, t = draw(st.integers(1, max_tracks)), draw(st.integers(1, max_frames))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    gt = rng.uniform([-0.04, -0.03, 0.10], [0.04, 0.03, 0.20], size=(n, t, 3))
    err = rng.normal(0.0, draw(st.sampled_from([1e-4, 1e-3, 5e-3, 2e-2])), size=(n, t, 3))
    vis = rng.random((n, t)) < draw(st.floats(0.0, 1.0))
    pvis = np.where(rng.random((n, t)) < draw(st.floats(0.0, 1.0)), vis, ~vis)
    return {"gt": gt, "err": err, "vis": vis, "pvis": pvis}


def _scores(case: dict[str, np.ndarray], err: np.ndarray | None = None, **kw) -> dict:
    e = case["err"] if err is None else err
    return tapvid3d_metrics(gt_xyz=case["gt"], pred_xyz=case["gt"] + e, gt_visible=case["vis"],
                            pred_visible=case["pvis"], fx=FX, fy=FY, **kw)


def _points(case: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    gt = case["gt"].reshape(-1, 3)
    return gt + case["err"].reshape(-1, 3), gt


@PROPERTY
@given(tracks(), st.data())
def test_regression_errors_ignore_frame_order(case, data):
    pred, gt = _points(case)
    order = np.array(data.draw(st.permutations(range(len(gt)))))
    a, b = regression_errors(pred, gt), regression_errors(pred[order], gt[order])
    for key in ("mae_m", "rmse_m", "displacement_m"):
        assert b[key] == pytest.approx(a[key], rel=1e-12)
    assert a["n_points"] == b["n_points"] == len(gt)


@PROPERTY
@given(tracks())
def test_identical_tracks_have_zero_error_and_perfect_scores(case):
    _pred, gt = _points(case)
    r = regression_errors(gt, gt.copy())
    assert (r["mae_m"], r["rmse_m"], r["displacement_m"]) == (0.0, 0.0, 0.0)
    vis = case["vis"].copy()
    vis.flat[0] = True
    for scaling in ("none", "median"):
        m = tapvid3d_metrics(gt_xyz=case["gt"], pred_xyz=case["gt"].copy(), gt_visible=vis, pred_visible=vis,
                             fx=FX, fy=FY, scaling=scaling)
        assert m["average_jaccard"] == m["average_pts_within_thresh"] == 1.0  # 100 in the paper's percent


@PROPERTY
@given(tracks())
def test_mae_displacement_rmse_chain(case):
    # |e|_1 <= sqrt(3) |e|_2 per point and Jensen over points: MAE <= disp / sqrt(3) <= RMSE, disp <= 3 MAE
    r = regression_errors(*_points(case))
    mae, disp, rmse = r["mae_m"], r["displacement_m"], r["rmse_m"]
    assert mae <= disp / np.sqrt(3) * (1 + 1e-12) <= rmse * (1 + 1e-9)
    assert disp <= 3 * mae * (1 + 1e-12)


@PROPERTY
@given(tracks(), st.floats(1e-3, 1e3), st.tuples(*[st.floats(-5, 5)] * 3))
def test_regression_errors_scale_with_the_tracks_and_ignore_a_common_shift(case, scale, shift):
    pred, gt = _points(case)
    base = regression_errors(pred, gt)
    scaled = regression_errors(pred * scale, gt * scale)
    moved = regression_errors(pred + shift, gt + shift)
    for key in ("mae_m", "rmse_m", "displacement_m"):
        assert scaled[key] == pytest.approx(base[key] * scale, rel=1e-9)
        assert moved[key] == pytest.approx(base[key], rel=1e-6, abs=1e-12)


@PROPERTY
@given(tracks(), st.sampled_from(["none", "median"]))
def test_every_score_is_a_fraction(case, scaling):
    if scaling == "median" and not (case["vis"] & case["pvis"]).any():
        case["vis"].flat[0] = case["pvis"].flat[0] = True  # median scaling needs a point seen by both
    m = _scores(case, scaling=scaling)
    for key in FRACTIONS:
        assert np.isnan(m[key]) or 0.0 <= m[key] <= 1.0, (key, m[key])
    if case["vis"].any():
        assert all(np.isfinite(m[key]) for key in FRACTIONS)


@PROPERTY
@given(tracks(), st.floats(1.0, 50.0))
def test_scores_never_improve_when_the_error_grows(case, factor):
    case["vis"].flat[0] = True
    base, worse = _scores(case), _scores(case, err=case["err"] * factor)
    for px in THRESHOLDS_PX:
        assert worse[f"pts_within_{px}"] <= base[f"pts_within_{px}"]
        assert worse[f"jaccard_{px}"] <= base[f"jaccard_{px}"]
    assert worse["occlusion_accuracy"] == base["occlusion_accuracy"]  # visibility alone decides it


@PROPERTY
@given(tracks(), st.data())
def test_tapvid_scores_ignore_frame_order(case, data):
    case["vis"].flat[0] = True
    order = np.array(data.draw(st.permutations(range(case["gt"].shape[1]))))
    shuffled = {k: v[:, order] for k, v in case.items()}
    a, b = _scores(case), _scores(shuffled)
    for key in FRACTIONS:
        assert b[key] == pytest.approx(a[key])


@PROPERTY
@given(tracks(), st.floats(0.2, 5.0))
def test_median_scaling_undoes_any_global_scale_of_the_prediction(case, scale):
    case["vis"].flat[0] = case["pvis"].flat[0] = True
    pred = case["gt"] + case["err"]
    common = dict(gt_xyz=case["gt"], gt_visible=case["vis"], pred_visible=case["pvis"], fx=FX, fy=FY, scaling="median")
    a = tapvid3d_metrics(pred_xyz=pred, **common)
    b = tapvid3d_metrics(pred_xyz=pred * scale, **common)
    assert b["scale_factor"] == pytest.approx(a["scale_factor"] / scale, rel=1e-9)
    for key in FRACTIONS:
        assert b[key] == pytest.approx(a[key])


def _rotation(q: tuple[float, float, float, float]) -> np.ndarray:
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


quaternions = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)


@PROPERTY
@given(quaternions, st.tuples(*[st.floats(-0.5, 0.5)] * 3), st.integers(MIN_FIT_POINTS + 2, 200),
       st.integers(0, 2**32 - 1))
def test_fit_recovers_a_random_rigid_transform_from_noiseless_points(q, t, n, seed):
    rot, t = _rotation(q), np.array(t)
    assert np.allclose(rot @ rot.T, np.eye(3)) and np.linalg.det(rot) == pytest.approx(1.0)
    xc = np.random.default_rng(seed).uniform([-0.04, -0.03, 0.10], [0.04, 0.03, 0.20], size=(n, 3))
    fit = fit_affine(xc, xc @ rot + t)
    np.testing.assert_allclose(fit.R, rot, atol=1e-8)
    np.testing.assert_allclose(fit.t, t, atol=1e-8)
    assert fit.residual_rms_m < 1e-10 and fit.n_points == n
    np.testing.assert_allclose(fit.invert(fit.apply(xc)), xc, atol=1e-10)


@PROPERTY
@given(st.integers(MIN_FIT_POINTS, 500), st.data())
def test_fit_frame_samples_are_distinct_sorted_and_seeded(n_eligible, data):
    n_fit = data.draw(st.integers(MIN_FIT_POINTS, max(MIN_FIT_POINTS, n_eligible - 1)))
    seed = data.draw(st.integers(0, 2**31))
    if n_fit >= n_eligible:
        return  # refused with the fix; covered in test_fit.py
    picks = sample_fit_indices(n_eligible, n_fit, seed=seed)
    assert len(picks) == n_fit and np.all(np.diff(picks) > 0) and 0 <= picks[0] and picks[-1] < n_eligible
    assert np.array_equal(picks, sample_fit_indices(n_eligible, n_fit, seed=seed))
