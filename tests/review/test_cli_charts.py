"""`labeltool progress` (text, --json, --csv, --charts) and the chart figures."""

import csv
import json

from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.review import TABLES, build_report
from labeltool.review.charts import correction_figure, figure_to_png, progress_figure, throughput_figure


def test_progress_json_equals_the_report_and_csv_exports(review_store, tmp_path):
    r = CliRunner().invoke(cli, ["--db", review_store.url, "progress", "--json", "--csv", str(tmp_path / "csv")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    expected = build_report(review_store)
    out.pop("generated_at"), expected.pop("generated_at")
    assert out == expected
    assert out["totals"]["done_pct"] == 25.0 and out["agreement"]["overall"][0]["mean_iou"] == 0.875
    with open(tmp_path / "csv" / "residents.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["resident"], r["to_do"], r["frames_per_hour"]) for r in rows] == [("ana", "13", "1.5"), ("ben", "14", "1.0")]
    with open(tmp_path / "csv" / "quality_by_proposer.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["proposer"], r["n"], r["mean_tip_px"]) for r in rows] == [("classical", "3", "1.5"), ("florence-sam2", "1", "5.0")]
    assert len(list((tmp_path / "csv").glob("*.csv"))) == len(TABLES) == 19


def test_progress_text_and_charts(review_store, tmp_path):
    r = CliRunner().invoke(cli, ["--db", review_store.url, "progress", "--charts", str(tmp_path / "png")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert ("2 videos, 1 / 8 frames done, 16 labels: 12 to do (1 corrected, not yet accepted), 2 accepted, "
            "1 rejected, 1 absent (25.0% done)") in r.stdout
    assert "proposer florence-sam2  1  0.7143" in r.stdout
    for name in ("progress", "corrections", "throughput"):
        data = (tmp_path / "png" / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_chart_contents(review_store):
    report = build_report(review_store)
    fig = progress_figure(report["videos"])
    bars = fig.axes[0].patches
    assert len(bars) == 5 * 2  # five segments per video
    widths = {round(b.get_x()): round(b.get_width(), 2) for b in bars[:1]}
    assert widths == {0: 12.5}  # B001: 1 accepted of 8 labels
    hist = correction_figure(report["corrections"])
    assert sum(p.get_height() for p in hist.axes[0].patches) == 4  # four compared labels
    assert sum(p.get_height() for p in hist.axes[1].patches) == 3  # three with a tip on both sides
    thr = throughput_figure(report["throughput"])
    assert sorted(p.get_height() for p in thr.axes[0].patches) == [0, 0, 1, 1, 1, 2]
    assert len(figure_to_png(thr)) > 5000
