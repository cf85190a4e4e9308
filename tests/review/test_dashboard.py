"""The dashboard callback with real sessions: a lead gets the hand-computed figures, others are refused."""

import gradio as gr
import pytest
from starlette.requests import Request

from labeltool.curate.login import login
from labeltool.review import TABLES
from labeltool.ui.auth import SESSION_COOKIE
from labeltool.ui.dashboard import (
    CHARTS,
    PAGE_ROWS,
    SHOWN,
    build_dashboard,
    dashboard_charts,
    dashboard_csv,
    dashboard_outputs,
    dashboard_page,
    shown_rows,
    totals_markdown,
)
from tests.review.builders import PASSWORDS


def request_for(store, user):
    token, _ = login(store, user, PASSWORDS[user])
    scope = {"type": "http", "method": "POST", "path": "/", "query_string": b"",
             "headers": [(b"cookie", f"{SESSION_COOKIE}={token}".encode())]}
    return gr.Request(request=Request(scope))


def test_lead_sees_the_hand_computed_figures(review_store):
    request = request_for(review_store, "lea")
    out = dashboard_outputs(review_store, request)
    totals, pager = out[:2]
    assert pager == "Videos: rows 1–2 of 2, page 1 of 1"
    assert totals.startswith("**25.0% done** — 2 videos, 1 / 8 frames done, 16 labels: 12 to do "
                             "(1 corrected, not yet accepted), 2 accepted, 1 rejected, 1 absent")
    assert "mean IoU 0.5786, median IoU 0.6571, mean tip displacement 2.667 px, unchanged 25.0%" in totals
    assert "(lane 0 vs lane 1, 2 labels): mean IoU 0.875, mean tip distance 0.5 px" in totals
    charts = dashboard_charts(review_store, request)  # the same report
    assert len(charts) == len(CHARTS)
    for png in charts:
        assert png.ndim == 3 and png.shape[2] == 3 and png.shape[1] == 700
    tables = dict(zip(SHOWN, out[2:2 + len(SHOWN)]))
    videos = tables["videos"].set_index("video")
    assert videos.loc["Suturing_B001", "to_do"] == 5 and videos.loc["Suturing_D001", "done_pct"] == 12.5
    assert videos.loc["Suturing_B001", "frames_done"] == 1
    residents = tables["residents"].set_index("resident")
    assert residents.loc["ana", "frames_per_hour"] == 1.5 and residents.loc["ben", "to_do"] == 14
    assert tables["quality_by_proposer"].set_index("proposer").loc["florence-sam2", "mean_tip_px"] == 5.0
    assert tables["agreement_by_pair"].iloc[0]["mean_iou"] == 0.875
    assert len(out) == 2 + len(SHOWN)  # no CSV is written on a refresh
    downloads, every = dashboard_csv(review_store, request)  # written when asked for, from the report shown
    with open(downloads["videos"]) as fh:
        assert fh.read().splitlines()[1].startswith("Suturing_B001,4,8,5,1,1,1,1,1,37.5,N/B/easy")
    assert list(downloads) == list(SHOWN) and len(every) == len(TABLES)


@pytest.mark.parametrize("user", ["ana", "ben"])
def test_residents_are_refused_on_the_server(review_store, user):
    with pytest.raises(gr.Error, match=f"needs the lead role; you are logged in as {user} \\(resident\\)"):
        dashboard_outputs(review_store, request_for(review_store, user))


def test_no_session_is_refused(review_store):
    anonymous = gr.Request(request=Request({"type": "http", "method": "POST", "path": "/", "query_string": b"", "headers": []}))
    with pytest.raises(gr.Error, match="Log in again"):
        dashboard_outputs(review_store, anonymous)


def test_builds_inside_a_tab_and_refreshes_on_select(review_store):
    with gr.Blocks() as demo:
        with gr.Tab("Dashboard"):
            build_dashboard(review_store)
    (fn,) = [f for f in demo.fns.values() if f.api_name == "dashboard_refresh"]
    assert {t[1] for t in fn.targets} == {"click", "select"}
    assert len(fn.outputs) == 2 + 2 * len(SHOWN) + 1  # totals, pager, tables; the CSV buttons hidden again
    (csv,) = [f for f in demo.fns.values() if f.api_name == "dashboard_csv"]
    assert len(csv.outputs) == len(SHOWN) + 1
    (charts,) = [f for f in demo.fns.values() if f.api_name == "dashboard_charts"]
    assert len(charts.outputs) == len(CHARTS) == 5  # the charts follow the tables


def test_the_video_tables_are_filtered_and_paged(review_store):
    request = request_for(review_store, "lea")
    dashboard_outputs(review_store, request)
    pager, videos, quality, agreement = dashboard_page(review_store, request, "D001", 1)
    assert list(videos["video"]) == ["Suturing_D001"] and pager == "Videos: rows 1–1 of 1, page 1 of 1 matching 'D001'"
    assert list(quality["video"]) == ["Suturing_D001"]
    pager, videos, _q, _a = dashboard_page(review_store, request, "ana", 1)  # by resident too
    assert list(videos["video"]) == ["Suturing_B001"]
    assert dashboard_page(review_store, request, "nothing like it", 1)[0].startswith("Videos: rows 0–0 of 0")


def test_shown_rows_pages_long_tables_and_keeps_the_newest_hours():
    videos = [{"video": f"Suturing_{i:03d}", "stratum": "s", "split": None, "assigned": None} for i in range(2 * PAGE_ROWS + 3)]
    hours = [{"user": "ana", "hour": f"2025-03-{d:02d} {h:02d}:00", "frames": 1, "edits": 1}
             for d in range(1, 29) for h in range(8, 17)]  # 252 hours of work
    report = {"videos": videos, "throughput": hours}
    page3, line = shown_rows(report, "videos", page=3)
    assert [r["video"] for r in page3] == [f"Suturing_{i:03d}" for i in range(2 * PAGE_ROWS, 2 * PAGE_ROWS + 3)]
    assert line == f"rows {2 * PAGE_ROWS + 1}–{2 * PAGE_ROWS + 3} of {2 * PAGE_ROWS + 3}, page 3 of 3"
    assert shown_rows(report, "videos", page=99)[0] == page3  # past the end: the last page
    newest, line = shown_rows(report, "throughput")
    assert len(newest) == 200 and newest[-1] == hours[-1] and newest[0] == hours[-200]
    assert line == "the newest 200 of 252 hour rows"


def test_totals_without_human_labels():
    report = {"totals": {"done_pct": 0.0, "videos": 0, "frames": 0, "frames_done": 0, "labels": 0, "to_do": 0,
                         "corrected": 0, "accepted": 0, "rejected": 0, "absent": 0},
              "quality": {"overall": []}, "agreement": {"overall": []}}
    assert totals_markdown(report) == ("**0.0% done** — 0 videos, 0 / 0 frames done, 0 labels: 0 to do "
                                       "(0 corrected, not yet accepted), 0 accepted, 0 rejected, 0 absent")
