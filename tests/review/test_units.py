"""The pure progress and quality functions on small tables."""

from datetime import datetime

import numpy as np

from labeltool.masks import mask_to_rle
from labeltool.review.export import rows_to_csv_text
from labeltool.review.progress import (
    LabelFact,
    RevisionFact,
    throughput,
    throughput_summary,
    video_progress,
    work_sets,
)
from labeltool.review.quality import CorrectionFact, corrections_to_rows, summarise


def test_work_sets_and_progress():
    labels = [LabelFact("v", 1, "left", 0, "accepted", "a"), LabelFact("v", 9, "right", 0, "absent", "a"),
              LabelFact("v", 2, "left", 0, "proposed"), LabelFact("w", 5, "left", 1, "corrected", "b")]
    work = work_sets({"v": {1, 2}}, {"u": {7, 8}, "v": {1, 2, 3}}, labels)
    # v keeps its selection (+ frame 9 labelled by hand); u has no selection: all its frames; w: lane-1 edit
    assert work == {"v": {1, 2, 9}, "u": {7, 8}, "w": {5}}
    rows = {r["video"]: r for r in video_progress(work, labels)}
    assert (rows["v"]["labels"], rows["v"]["to_do"], rows["v"]["accepted"], rows["v"]["absent"]) == (6, 4, 1, 1)
    assert rows["w"]["to_do"] == 2  # lane 1 labels do not count for lane-0 progress


def test_throughput_ignores_proposals_and_buckets_by_hour():
    t = lambda h, m: datetime(2025, 1, 1, h, m)  # noqa: E731
    revs = [RevisionFact("a", "v", 1, "edit", t(9, 59)), RevisionFact("a", "v", 1, "accept", t(9, 59)),
            RevisionFact("a", "v", 2, "edit", t(10, 0)), RevisionFact("a", "v", 3, "propose", t(10, 1))]
    rows = throughput(revs)
    assert rows == [{"user": "a", "hour": "2025-01-01 09:00", "frames": 1, "edits": 2},
                    {"user": "a", "hour": "2025-01-01 10:00", "frames": 1, "edits": 1}]
    assert throughput_summary(rows) == {"a": {"active_hours": 2, "frames": 2, "edits": 3, "frames_per_hour": 1.0}}


def test_corrections_and_csv():
    a = np.zeros((8, 8), bool)
    a[0:4, 0:4] = True
    b = np.zeros((8, 8), bool)
    b[0:4, 0:2] = True
    def fact(status, human, tip):
        return CorrectionFact("v", "s", "p", "r", 1, 0, "left", status, mask_to_rle(a), (1.0, 1.0), mask_to_rle(human), tip)
    rows = corrections_to_rows([fact("corrected", b, (4.0, 5.0)), fact("rejected", b, None), fact("accepted", a, (1.0, 1.0))])
    assert [(r["iou"], r["tip_px"], r["unchanged"]) for r in rows] == [(0.5, 5.0, False), (1.0, 0.0, True)]
    (summary,) = summarise(rows, "video")
    assert summary["mean_iou"] == 0.75 and summary["unchanged_pct"] == 50.0
    text = rows_to_csv_text([{"a": 1, "b": None}, {"a": 2, "c": "x,y"}])
    assert text == 'a,b,c\n1,,\n2,,"x,y"\n'


def test_charts_aggregate_when_the_store_grows():
    from labeltool.review.charts import progress_bars, throughput_buckets

    rows = [{"video": f"v{i:02d}", "stratum": "NB" if i % 3 else "EC", "labels": 10, "to_do": 4, "corrected": 1,
             "accepted": 5, "rejected": 1, "absent": 0, "done_pct": 60.0} for i in range(45)]
    assert progress_bars(rows[:40]) == rows[:40]  # one bar per video up to 40
    bars = progress_bars(rows)
    assert [b["video"] for b in bars] == ["EC (15 videos)", "NB (30 videos)"]
    assert bars[1]["labels"] == 300 and bars[1]["accepted"] == 150 and bars[1]["done_pct"] == 60.0
    hours = [{"user": "ana", "hour": f"2026-09-{d:02d} {h:02d}:00", "frames": 2} for d in range(1, 29) for h in (9, 14)]
    unit, frames = throughput_buckets(hours)  # 56 hours > 40 buckets: per day, 28 days
    assert unit == "day" and len(frames) == 28 and frames[("ana", "2026-09-03")] == 4
    unit, frames = throughput_buckets(hours, max_buckets=10)  # 28 days > 10: per ISO week
    assert unit == "week" and sum(frames.values()) == 112 and ("ana", "2026-W36") in frames
