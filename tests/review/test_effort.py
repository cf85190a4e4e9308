"""Effort figures from the revision history: a scripted store with known edits and clock times
(tests/review/effort_builders.py), read back through the report and `labeltool progress`."""

import csv
import json
from datetime import datetime, timedelta

import pytest
from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.review import build_report
from labeltool.review.effort import RevisionFact, active_seconds, summarise_effort, worked_from

T0 = datetime(2025, 3, 4, 9)

COLUMNS = ("labels", "accepted", "actions", "edits", "edits_per_label", "frames_done", "active_s",
           "active_s_per_frame", "proposals", "unmodified", "unmodified_pct", "median_correction_iou")


def _pick(row: dict) -> tuple:
    return tuple(row[c] for c in COLUMNS)


def test_effort_per_resident_video_proposer_run_and_model(effort_store) -> None:
    effort = build_report(effort_store)["effort"]
    # ana: 6 classical labels, 3 edits (B1 right mask + tip, B2 left absent), 130 s on 3 finished frames,
    # 4 of 6 proposals accepted as they were; correction IoUs 1, 1, 1, 0.6 (18/30), 0 (absent), 1
    ana = (6, 6, 8, 3, 0.5, 3, 130.0, 43.33, 6, 4, 66.67, 1.0)
    # ben: D0 left corrected 30 -> 42 px (IoU 30/42) then accepted, D0 right as proposed, D1 right
    # corrected but not accepted (60 s, not a finished frame), D2 drawn from scratch (120 + 30 + 30 s)
    ben = (5, 4, 7, 3, 0.75, 2, 300.0, 120.0, 2, 1, 50.0, 0.8571)
    assert {r["resident"]: _pick(r) for r in effort["by_resident"]} == {"ana": ana, "ben": ben}
    assert {r["video"]: _pick(r) for r in effort["by_video"]} == {"Suturing_B001": ana, "Suturing_D001": ben}
    learned = (3, 2, 4, 1, 0.5, 1, 120.0, 60.0, 2, 1, 50.0, 0.8571)
    assert {r["proposer"]: _pick(r) for r in effort["by_proposer"]} == {
        "classical": ana, "learned": learned,
        "scratch": (2, 2, 3, 2, 1.0, 1, 180.0, 180.0, 0, 0, None, None),
    }
    assert {r["run"]: _pick(r) for r in effort["by_run"]} == {1: ana, 2: learned}
    assert {r["model"]: _pick(r) for r in effort["by_model"]} == {1: learned}
    assert _pick(effort["overall"][0]) == (11, 10, 15, 6, 0.6, 5, 430.0, 74.0, 8, 5, 62.5, 1.0)
    by_label = {(r["video"][-4:], r["frame"], r["tool"]): r for r in effort["labels"]}
    b1r = by_label[("B001", 1, "right")]
    assert (b1r["actions"], b1r["edits"], b1r["active_s"], b1r["correction_iou"], b1r["tip_px"]) == (3, 2, 80.0, 0.6, 3.0)
    assert by_label[("B001", 2, "left")]["active_s"] == 0.0  # 18.5 minutes after the last action: a break


def test_models_view_rows(effort_store) -> None:
    (row,) = build_report(effort_store)["models"]
    assert {k: row[k] for k in ("model", "name", "kind", "train_frames", "train_videos", "val_frames", "val_iou",
                                "val_tip_px", "unseen_iou", "corrected", "unmodified_pct",
                                "median_correction_iou", "edits_per_label")} == {
        "model": 1, "name": "learned-1", "kind": "learned", "train_frames": 6, "train_videos": 1, "val_frames": 4,
        "val_iou": 0.91, "val_tip_px": 2.5, "unseen_iou": 0.8, "corrected": 2, "unmodified_pct": 50.0,
        "median_correction_iou": 0.8571, "edits_per_label": 0.5,
    }


def test_progress_json_and_csv_carry_the_effort(effort_store, tmp_path) -> None:
    runner = CliRunner()
    url = effort_store.url
    res = runner.invoke(cli, ["--db", url, "progress", "--json", "--csv", str(tmp_path / "csv")])
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert report["effort"]["overall"][0]["active_s_per_frame"] == 74.0
    with open(tmp_path / "csv" / "effort_by_proposer.csv", newline="") as fh:
        rows = {r["proposer"]: r for r in csv.DictReader(fh)}
    assert (rows["learned"]["edits_per_label"], rows["learned"]["unmodified_pct"]) == ("0.5", "50.0")
    assert rows["scratch"]["unmodified_pct"] == ""
    with open(tmp_path / "csv" / "models.csv", newline="") as fh:
        assert [(r["name"], r["median_correction_iou"]) for r in csv.DictReader(fh)] == [("learned-1", "0.8571")]
    text = runner.invoke(cli, ["--db", url, "progress"])
    assert text.exit_code == 0 and "effort per proposer" in text.output and "scratch" in text.output


def _rev(label: int, version: int, seconds: float, user: str | None = "ana", action: str = "edit", **kw) -> RevisionFact:
    return RevisionFact(label, version, user, action, T0 + timedelta(seconds=seconds), **kw)


def test_gaps_up_to_five_minutes_count_and_longer_ones_do_not() -> None:
    revs = [_rev(1, 2, 0), _rev(1, 3, 300), _rev(2, 2, 601), _rev(2, 3, 605, user="ben"),
            _rev(3, 1, 610, user=None, action="propose")]
    assert active_seconds(revs) == {(1, 2): 0.0, (1, 3): 300.0, (2, 2): 0.0, (2, 3): 0.0}


def test_the_proposal_worked_from_is_the_last_one_before_the_first_human_action() -> None:
    first, second = {"rle": "a"}, {"rle": "b"}
    revs = [_rev(1, 1, 0, None, "propose", proposal=first), _rev(1, 2, 5, None, "propose", proposal=second),
            _rev(1, 3, 9), _rev(1, 4, 12, None, "propose", proposal={"rle": "c"})]
    assert worked_from(revs) is second
    assert worked_from([_rev(1, 1, 0)]) is None
    with pytest.raises(ValueError, match="unknown effort group"):
        summarise_effort([], "stratum")
