"""End to end on the synthetic dataset: store → labels → depth → fit → report, through the CLI."""

import csv
import json

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.record import LabelStatus
from tests.track3d.builders import store_gt_labels, store_gt_run

SYNTH = ["--camera", "pinhole", "--fit-scope", "video", "--fit-frames", "12"]


def run_eval(url, out, *args):
    result = CliRunner().invoke(cli, ["--db", url, "evaluate", "--out", str(out), *args], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return json.loads((out / "metrics.json").read_text())


def summary(report, i=0):
    return report["sources"][i]["summary"]


def test_ground_truth_tips_and_tip_depth_recover_the_world_tracks(ingested_store, synth_dir, tmp_path):
    report = run_eval(ingested_store.url, tmp_path / "r", "--labels", "gt", "--depth", "gt-tip",
                      "--gt-dir", str(synth_dir), *SYNTH, "--no-plots")
    both = summary(report)["both"]
    assert both["displacement_m"] < 0.001 and summary(report)["left"]["displacement_m"] < 0.001
    assert both["tapvid3d"]["average_jaccard"] > 0.99
    assert both["tapvid3d"]["average_pts_within_thresh"] > 0.99
    assert both["tapvid3d"]["occlusion_accuracy"] == 1.0
    assert both["n_points"] > 60  # most of the 3 x 30 frames x 2 tools, minus fit frames and hidden tips
    assert set(report["sources"][0]["fits"]) == {f"{v}/{t}" for v in ("Suturing_B001", "Suturing_C001", "Suturing_D001")
                                                 for t in ("left", "right")}


def test_gt_depth_maps_with_stored_labels_and_a_noisy_run_in_one_report(ingested_store, synth_dir, tmp_path):
    store_gt_labels(ingested_store, synth_dir, status=LabelStatus.ACCEPTED)
    run_id = store_gt_run(ingested_store, synth_dir, tip_noise_px=4.0, seed=1)
    out = tmp_path / "r"
    report = run_eval(ingested_store.url, out, "--labels", "accepted", "--labels", f"run:{run_id}", "--labels", "gt",
                      "--depth", "gt", "--gt-dir", str(synth_dir), *SYNTH)
    accepted, noisy, gt = (summary(report, i)["both"] for i in range(3))
    # Depth read from the exact depth map at ground-truth tips: sub-millimetre world tracks.
    assert gt["displacement_m"] < 0.001 and gt["tapvid3d"]["average_jaccard"] > 0.9
    # The same tips stored as accepted labels score the same; 4 px of tip noise scores worse.
    assert accepted["displacement_m"] == pytest.approx(gt["displacement_m"], rel=0.05)
    assert noisy["displacement_m"] > 2 * gt["displacement_m"]
    assert noisy["tapvid3d"]["average_jaccard"] < gt["tapvid3d"]["average_jaccard"]
    assert [s["title"] for s in report["sources"]] == ["accepted labels", f"run {run_id} (noisy-gt)", "ground-truth tips"]

    table = (out / "table.md").read_text()
    assert "| Tooltip detection | Tool | MAE (m) | RMSE (m) | Disp. error (m) | 3D-AJ | APD |" in table
    assert table.count("| Both |") == 3 and "Suturing_C001" in table
    with (out / "per_frame.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * 90 * 2
    scored = [r for r in rows if r["labels"] == "gt" and r["evaluated"] == "1" and r["pred_visible"] == "1"]
    err = np.array([float(r["error_m"]) for r in scored])
    assert np.mean(err) == pytest.approx(gt["displacement_m"], rel=1e-6)
    assert all(r["fit"] == "0" for r in scored)
    pngs = sorted(p.name for p in out.glob("trajectory_*.png"))
    assert pngs == [f"trajectory_Suturing_{v}001_{t}.png" for v in "BCD" for t in ("left", "right")]
    img = cv2.imread(str(out / pngs[0]))
    assert img is not None and img.shape[0] > 300 and img.std() > 10


def test_one_dataset_fit_cannot_follow_per_video_cameras_and_paper_mode_runs(ingested_store, synth_dir, tmp_path):
    base = ["--labels", "gt", "--depth", "gt-tip", "--gt-dir", str(synth_dir), "--no-plots", "--fit-frames", "40"]
    per_video = summary(run_eval(ingested_store.url, tmp_path / "a", *base, "--camera", "pinhole",
                                 "--fit-scope", "video", "--fit-frames", "12"))["both"]
    dataset = summary(run_eval(ingested_store.url, tmp_path / "b", *base, "--camera", "pinhole"))["both"]
    paper = summary(run_eval(ingested_store.url, tmp_path / "c", *base, "--camera", "paper",
                             "--scaling", "median"))["both"]
    # Every synthetic surgeon has his own camera: one R|t for all videos leaves centimetre errors.
    assert dataset["displacement_m"] > 10 * per_video["displacement_m"]
    # Paper mode (Xc = [u, v, depth]) is affine in pixels, so it is close but not exact.
    assert per_video["displacement_m"] < paper["displacement_m"] < 0.05
    assert 0 < paper["tapvid3d"]["average_jaccard"] <= 1


def test_frames_flagged_difficult_are_left_out_of_every_score_unless_asked(ingested_store, synth_dir, tmp_path):
    from labeltool.curate.flags import with_difficult
    from labeltool.store.labels import labels_of_video, save_label
    from labeltool.store.videos import get_video

    store_gt_labels(ingested_store, synth_dir, status=LabelStatus.ACCEPTED)

    def flag(session):  # frames 3..7 of B001 difficult
        for rec in labels_of_video(session, get_video(session, "Suturing_B001").id):
            if 3 <= rec.frame_index <= 7:
                save_label(session, with_difficult(rec, True), frame_id=rec.frame_id, expected_version=rec.version,
                           user_id=None, action="difficult")

    ingested_store.write(flag)
    base = ["--labels", "accepted", "--labels", "gt", "--depth", "gt-tip", "--gt-dir", str(synth_dir), *SYNTH,
            "--no-plots"]

    def covered(out):
        with (out / "per_frame.csv").open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["video"] == "Suturing_B001"]
        return {(r["labels"], int(r["frame_index"])) for r in rows if r["covered"] == "1"}

    default = run_eval(ingested_store.url, tmp_path / "a", *base)
    assert default["difficult_frames_left_out"] == 5
    left_out = covered(tmp_path / "a")
    assert not any(3 <= f <= 7 for _, f in left_out) and any(f == 8 for _, f in left_out)
    assert "5 frames flagged difficult are left out" in (tmp_path / "a" / "table.md").read_text()
    included = run_eval(ingested_store.url, tmp_path / "b", *base, "--include-difficult")
    assert included["difficult_frames_left_out"] == 0
    assert {("accepted", f) for f in range(3, 8)} <= covered(tmp_path / "b")
