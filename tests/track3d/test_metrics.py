"""The paper's metrics: regression errors and TAPVid-3D AJ/APD/occlusion accuracy."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from labeltool.track3d.metrics import (
    THRESHOLDS_PX,
    intrinsics_for_short_side,
    mean_over_videos,
    regression_errors,
    tapvid3d_metrics,
)


def golden_inputs():
    """The issue's vector: T = 5, N = 2, intrinsics [500, 500, 320, 240] used as given."""
    t = np.arange(5)
    gt = np.zeros((2, 5, 3))
    gt[0, :, 0], gt[0, :, 2] = 0.01 * t, 0.10
    gt[1, :, 0], gt[1, :, 1], gt[1, :, 2] = 0.02, 0.01 * (t + 1), 0.20
    pred = gt.copy()
    pred[0, :, 0] += [0.00015, 0.0005, 0.001, 0.0025, 0.004]
    pred[1, :, 0] += [0.0003, 0.001, 0.0, 0.005, 0.01]
    gt_occ = np.zeros((2, 5), bool)
    gt_occ[0, 4] = gt_occ[1, 2] = True
    pred_occ = np.zeros((2, 5), bool)
    pred_occ[1, 1] = True
    return dict(gt_xyz=gt, pred_xyz=pred, gt_visible=~gt_occ, pred_visible=~pred_occ, fx=500.0, fy=500.0)


def test_golden_vector_of_the_tapvid3d_reference():
    m = tapvid3d_metrics(**golden_inputs(), scaling="none")
    assert m["occlusion_accuracy"] == pytest.approx(0.7)
    within = [m[f"pts_within_{px}"] for px in THRESHOLDS_PX]
    jaccard = [m[f"jaccard_{px}"] for px in THRESHOLDS_PX]
    assert within == pytest.approx([0.25, 0.25, 0.5, 0.625, 0.875])
    assert jaccard == pytest.approx([0.133333, 0.133333, 0.214286, 0.307692, 0.545455], abs=1e-6)
    assert m["average_jaccard"] == pytest.approx(0.266820, abs=1e-6)
    assert m["average_pts_within_thresh"] == pytest.approx(0.5)


def test_threshold_is_strict_and_uses_the_given_depth():
    # An error exactly on the 1-px radius (z / f = 0.0002 m) is not within it.
    gt = np.array([[[0.0, 0.0, 0.1]]])
    on_radius = gt + [0.0002, 0.0, 0.0]
    args = dict(gt_visible=np.ones((1, 1), bool), pred_visible=np.ones((1, 1), bool), fx=500.0, fy=500.0)
    assert tapvid3d_metrics(gt_xyz=gt, pred_xyz=on_radius, **args)["pts_within_1"] == 0.0
    assert tapvid3d_metrics(gt_xyz=gt, pred_xyz=on_radius * [0.999, 1, 1], **args)["pts_within_1"] == 1.0
    # Same points in world coordinates (z = 5 m), the camera depth passed separately.
    world = gt + [0.0, 0.0, 4.9]
    m = tapvid3d_metrics(gt_xyz=world, pred_xyz=world + [0.00019, 0, 0], depth_z=np.full((1, 1), 0.1), **args)
    assert m["pts_within_1"] == 1.0


def test_median_scaling_undoes_a_global_scale_about_the_camera():
    inputs = golden_inputs()
    plain = tapvid3d_metrics(**inputs, scaling="median")
    centre = np.array([0.3, -0.2, 1.0])
    shifted = dict(inputs, gt_xyz=inputs["gt_xyz"] + centre, pred_xyz=(inputs["pred_xyz"] * 3.7) + centre,
                   depth_z=inputs["gt_xyz"][..., 2])
    scaled = tapvid3d_metrics(**shifted, scaling="median", origin_xyz=centre)
    assert scaled["average_jaccard"] == pytest.approx(plain["average_jaccard"])
    assert scaled["scale_factor"] == pytest.approx(plain["scale_factor"] / 3.7)


def test_missing_predictions_are_misses_and_bad_arguments_are_named():
    inputs = golden_inputs()
    pred = inputs["pred_xyz"].copy()
    pred[0, 0] = np.nan  # the one point that was within 1 px
    m = tapvid3d_metrics(**dict(inputs, pred_xyz=pred))
    assert m["pts_within_1"] == pytest.approx(1 / 8)
    with pytest.raises(ValueError, match="scaling must be one of"):
        tapvid3d_metrics(**inputs, scaling="mean")
    with pytest.raises(ValueError, match=r"pred_xyz has shape \(2, 4, 3\)"):
        tapvid3d_metrics(**dict(inputs, pred_xyz=pred[:, :4]))
    with pytest.raises(ValueError, match="positive camera depth"):
        tapvid3d_metrics(**inputs, depth_z=np.zeros((2, 5)))


def test_regression_errors_pool_xyz_and_mean_displacement():
    pred = np.array([[0.003, 0.0, 0.004], [0.0, 0.0, 0.0]])
    gt = np.zeros((2, 3))
    m = regression_errors(pred, gt)
    assert m["mae_m"] == pytest.approx(0.007 / 6)
    assert m["rmse_m"] == pytest.approx(np.sqrt(0.000025 / 6))
    assert m["displacement_m"] == pytest.approx(0.0025)
    assert np.isnan(regression_errors(np.zeros((0, 3)), np.zeros((0, 3)))["mae_m"])
    with pytest.raises(ValueError, match="drop frames without a prediction"):
        regression_errors(np.full((1, 3), np.nan), gt[:1])


def test_intrinsics_are_scaled_to_a_256_short_side_and_videos_average():
    assert intrinsics_for_short_side(700.0, 690.0, (640, 480)) == pytest.approx((700 * 256 / 480, 690 * 256 / 480))
    avg = mean_over_videos([{"average_jaccard": 0.5, "n_points": 3}, {"average_jaccard": float("nan"), "n_points": 0},
                            {"average_jaccard": 0.9, "n_points": 2}])
    assert avg["average_jaccard"] == pytest.approx(0.7) and avg["n_points"] == 5 and avg["n_videos"] == 3


tracks = st.tuples(st.integers(1, 3), st.integers(1, 6)).flatmap(
    lambda nt: st.tuples(
        st.lists(st.floats(-0.05, 0.05), min_size=nt[0] * nt[1] * 3, max_size=nt[0] * nt[1] * 3),
        st.lists(st.floats(-0.01, 0.01), min_size=nt[0] * nt[1] * 3, max_size=nt[0] * nt[1] * 3),
        st.lists(st.booleans(), min_size=nt[0] * nt[1], max_size=nt[0] * nt[1]),
        st.lists(st.booleans(), min_size=nt[0] * nt[1], max_size=nt[0] * nt[1]),
        st.just(nt),
    )
)


def _arrays(case):
    xyz, err, vis, pvis, (n, t) = case
    gt = np.array(xyz).reshape(n, t, 3) + [0, 0, 0.15]
    return gt, np.array(err).reshape(n, t, 3), np.array(vis).reshape(n, t), np.array(pvis).reshape(n, t)


@settings(max_examples=60, deadline=None)
@given(tracks)
def test_zero_error_with_correct_visibility_scores_one(case):
    gt, _, vis, _ = _arrays(case)
    vis[0, 0] = True  # at least one visible point
    m = tapvid3d_metrics(gt_xyz=gt, pred_xyz=gt.copy(), gt_visible=vis, pred_visible=vis, fx=600.0, fy=600.0)
    assert m["average_jaccard"] == 1.0 and m["average_pts_within_thresh"] == 1.0 and m["occlusion_accuracy"] == 1.0


@settings(max_examples=60, deadline=None)
@given(tracks, st.floats(-np.pi, np.pi), st.floats(-1, 1))
def test_rigid_motion_and_track_order_do_not_change_the_scores(case, angle, shift):
    gt, err, vis, pvis = _arrays(case)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    base = tapvid3d_metrics(gt_xyz=gt, pred_xyz=gt + err, gt_visible=vis, pred_visible=pvis, fx=500.0, fy=520.0)
    moved = tapvid3d_metrics(
        gt_xyz=gt @ rot.T + shift, pred_xyz=(gt + err) @ rot.T + shift, gt_visible=vis,
        pred_visible=pvis, fx=500.0, fy=520.0, depth_z=gt[..., 2],
    )
    order = np.arange(gt.shape[0])[::-1]
    flipped = tapvid3d_metrics(gt_xyz=gt[order], pred_xyz=(gt + err)[order], gt_visible=vis[order],
                               pred_visible=pvis[order], fx=500.0, fy=520.0)
    for key in ("average_jaccard", "average_pts_within_thresh", "occlusion_accuracy"):
        assert moved[key] == pytest.approx(base[key], nan_ok=True)
        assert flipped[key] == pytest.approx(base[key], nan_ok=True)


@settings(max_examples=60, deadline=None)
@given(tracks)
def test_jaccard_never_exceeds_pts_within_and_regression_bounds_hold(case):
    gt, err, vis, pvis = _arrays(case)
    m = tapvid3d_metrics(gt_xyz=gt, pred_xyz=gt + err, gt_visible=vis, pred_visible=pvis, fx=500.0, fy=500.0)
    if vis.any():
        for px in THRESHOLDS_PX:
            assert m[f"jaccard_{px}"] <= m[f"pts_within_{px}"] + 1e-12
        within = [m[f"pts_within_{px}"] for px in THRESHOLDS_PX]
        assert within == sorted(within)  # a larger radius never holds fewer points
    r = regression_errors((gt + err).reshape(-1, 3), gt.reshape(-1, 3))
    assert r["mae_m"] <= r["rmse_m"] + 1e-15
    assert r["displacement_m"] <= np.sqrt(3) * r["rmse_m"] + 1e-15
