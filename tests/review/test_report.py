"""Every dashboard / `progress --json` figure on the seeded review store, computed by hand.

The store is described in tests/review/builders.py. Masks are 6 rows tall, so a mask of
columns a:b has 6 * (b - a) pixels.
"""

import pytest

from labeltool.review import build_report

P = pytest.approx


@pytest.fixture(scope="module")
def report(review_db):
    from labeltool.store import Store

    s = Store.open(f"sqlite:///{review_db}")
    yield build_report(s)
    s.close()


def test_progress_per_video(report):
    by_video = {r["video"]: r for r in report["videos"]}
    assert set(by_video) == {"Suturing_B001", "Suturing_D001"}  # C001: not sampled, assigned or labelled
    b, d = by_video["Suturing_B001"], by_video["Suturing_D001"]
    # B001: 4 frames -> 8 labels; ana accepted 1, corrected 1, marked 1 absent, rejected 1: the correction
    # nobody accepted yet is still to do, and frame 1 (absent + rejected) is the one frame done
    counts = (b["frames"], b["labels"], b["to_do"], b["accepted"], b["corrected"], b["absent"], b["rejected"])
    assert counts == (4, 8, 5, 1, 1, 1, 1)
    assert b["done_pct"] == 37.5 and b["frames_done"] == 1 and b["assigned"] == "ana" and b["stratum"] == "N/B/easy"
    # D001: ben corrected then accepted one label: it counts once, as accepted
    assert (d["labels"], d["to_do"], d["accepted"], d["corrected"]) == (8, 7, 1, 0)
    assert d["done_pct"] == 12.5 and d["frames_done"] == 0 and d["stratum"] == "E/D/hard"
    assert {b["split"], d["split"]} == {"train", "val"}
    assert report["totals"] == {"frames": 8, "labels": 16, "to_do": 12, "corrected": 1, "accepted": 2,
                                "rejected": 1, "absent": 1, "frames_done": 1, "videos": 2, "done_pct": 25.0}


def test_progress_per_resident_and_throughput(report):
    ana, ben = report["residents"]
    # ana: B001 lane 0 (5 of 8 left: her correction is not accepted yet) + D001 lane 1 (8 of 8 left)
    assert ana == {"resident": "ana", "videos": 2, "assigned_labels": 16, "to_do": 13, "corrected": 1,
                   "accepted": 1, "rejected": 1, "absent": 1, "active_hours": 2, "frames_per_hour": 1.5}
    # ben: D001 lane 0 (7 left) + B001 lane 1 (7 left: his correction is not accepted yet); accepted D001 f0
    # left and B001 f0 left (lane 1)
    assert ben == {"resident": "ben", "videos": 2, "assigned_labels": 16, "to_do": 14, "corrected": 1,
                   "accepted": 2, "rejected": 0, "absent": 0, "active_hours": 2, "frames_per_hour": 1.0}
    assert report["throughput"] == [
        {"user": "ana", "hour": "2025-03-04 10:00", "frames": 2, "edits": 3},  # frames 0 and 1 of B001
        {"user": "ana", "hour": "2025-03-04 11:00", "frames": 1, "edits": 1},
        {"user": "ben", "hour": "2025-03-04 10:00", "frames": 1, "edits": 2},
        {"user": "ben", "hour": "2025-03-04 12:00", "frames": 1, "edits": 2},
    ]


def test_corrections_against_the_first_proposal(report):
    rows = {(r["video"], r["frame"], r["tool"]): r for r in report["corrections"]}
    assert set(rows) == {("Suturing_B001", 0, "left"), ("Suturing_B001", 0, "right"),
                         ("Suturing_B001", 1, "left"), ("Suturing_D001", 0, "left")}  # rejected left out
    assert rows[("Suturing_B001", 0, "left")]["iou"] == 1.0 and rows[("Suturing_B001", 0, "left")]["unchanged"]
    assert rows[("Suturing_B001", 0, "right")]["iou"] == P(18 / 30) and rows[("Suturing_B001", 0, "right")]["tip_px"] == P(3.0)
    assert rows[("Suturing_B001", 1, "left")]["iou"] == 0.0 and rows[("Suturing_B001", 1, "left")]["tip_px"] is None
    d = rows[("Suturing_D001", 0, "left")]
    assert d["iou"] == P(30 / 42, abs=1e-6) and d["tip_px"] == P(5.0) and d["proposer"] == "florence-sam2"
    q = report["quality"]
    b001 = {"n": 3, "mean_iou": P((1 + 0.6 + 0) / 3, abs=1e-4), "median_iou": 0.6, "n_tip": 2,
            "mean_tip_px": 1.5, "median_tip_px": 1.5, "unchanged_pct": 33.33}
    d001 = {"n": 1, "mean_iou": P(30 / 42, abs=1e-4), "median_iou": P(30 / 42, abs=1e-4), "n_tip": 1,
            "mean_tip_px": 5.0, "median_tip_px": 5.0, "unchanged_pct": 0.0}
    assert q["by_video"] == [{"video": "Suturing_B001", **b001}, {"video": "Suturing_D001", **d001}]
    assert q["by_stratum"] == [{"stratum": "E/D/hard", **d001}, {"stratum": "N/B/easy", **b001}]
    assert q["by_proposer"] == [{"proposer": "classical", **b001}, {"proposer": "florence-sam2", **d001}]
    assert q["by_resident"] == [{"resident": "ana", **b001}, {"resident": "ben", **d001}]
    ious = [1, 0.6, 0, 30 / 42]
    assert q["overall"] == [{"group": "all", "n": 4, "mean_iou": P(sum(ious) / 4, abs=1e-4),
                             "median_iou": P((0.6 + 30 / 42) / 2, abs=1e-4), "n_tip": 3,
                             "mean_tip_px": P(8 / 3, abs=1e-3), "median_tip_px": 3.0, "unchanged_pct": 25.0}]


def test_inter_annotator_agreement(report):
    # B001 frame 0: left both as proposed (IoU 1, 0 px); right cols 9:12 vs 9:13 (18/24, 1 px)
    rows = sorted((r["tool"], r["iou"], r["tip_px"], r["pair"]) for r in report["agreements"])
    assert rows == [("left", 1.0, 0.0, "ana / ben"), ("right", 0.75, 1.0, "ana / ben")]
    expected = {"n": 2, "mean_iou": 0.875, "median_iou": 0.875, "n_tip": 2, "mean_tip_px": 0.5, "median_tip_px": 0.5}
    assert report["agreement"]["overall"] == [{"group": "all", **expected}]
    assert report["agreement"]["by_pair"] == [{"pair": "ana / ben", **expected}]
    assert report["agreement"]["by_video"] == [{"video": "Suturing_B001", **expected}]


def test_an_empty_store_reports_nothing(store):
    r = build_report(store)
    assert r["videos"] == [] and r["residents"] == [] and r["corrections"] == [] and r["quality"]["overall"] == []
    assert r["totals"]["labels"] == 0 and r["totals"]["done_pct"] == 0.0


def test_agreement_leaves_out_frames_flagged_difficult_unless_asked(review_store):
    from labeltool.curate.flags import with_difficult
    from labeltool.store.labels import get_label, save_label
    from labeltool.store.users import get_user
    from labeltool.store.videos import get_frame, get_video

    def flag(session):  # ben (lane 1) says B001 frame 0 is difficult
        frame = get_frame(session, get_video(session, "Suturing_B001").id, 0)
        for tool in ("left", "right"):
            cur = get_label(session, frame.id, tool, lane=1)
            save_label(session, with_difficult(cur, True), frame_id=frame.id, expected_version=cur.version,
                       user_id=get_user(session, "ben").id, action="difficult", lane=1)

    review_store.write(flag)
    default = build_report(review_store)["agreement"]
    assert default["overall"] == [] and default["difficult_left_out"] == 2
    included = build_report(review_store, include_difficult=True)["agreement"]
    assert included["overall"][0]["n"] == 2 and included["overall"][0]["mean_iou"] == P(0.875)
    assert included["difficult_left_out"] == 0
