"""The dashboard callback with real sessions: a lead gets the hand-computed figures, others are refused."""

import gradio as gr
import pytest
from starlette.requests import Request

from labeltool.curate.login import login
from labeltool.review import TABLES
from labeltool.ui.auth import SESSION_COOKIE
from labeltool.ui.dashboard import CHARTS, SHOWN, build_dashboard, dashboard_outputs, totals_markdown
from tests.review.builders import PASSWORDS


def request_for(store, user):
    token, _ = login(store, user, PASSWORDS[user])
    scope = {"type": "http", "method": "POST", "path": "/", "query_string": b"",
             "headers": [(b"cookie", f"{SESSION_COOKIE}={token}".encode())]}
    return gr.Request(request=Request(scope))


def test_lead_sees_the_hand_computed_figures(review_store):
    out = dashboard_outputs(review_store, request_for(review_store, "lea"))
    totals, progress_png, throughput_png, corrections_png, effort_png, models_png = out[:1 + len(CHARTS)]
    assert totals.startswith("**25.0% done** — 2 videos, 1 / 8 frames done, 16 labels: 12 to do "
                             "(1 corrected, not yet accepted), 2 accepted, 1 rejected, 1 absent")
    assert "mean IoU 0.5786, median IoU 0.6571, mean tip displacement 2.667 px, unchanged 25.0%" in totals
    assert "(lane 0 vs lane 1, 2 labels): mean IoU 0.875, mean tip distance 0.5 px" in totals
    assert progress_png.ndim == 3 and progress_png.shape[2] == 3 and progress_png.shape[1] == 700
    tables = dict(zip(SHOWN, out[1 + len(CHARTS):1 + len(CHARTS) + len(SHOWN)]))
    videos = tables["videos"].set_index("video")
    assert videos.loc["Suturing_B001", "to_do"] == 5 and videos.loc["Suturing_D001", "done_pct"] == 12.5
    assert videos.loc["Suturing_B001", "frames_done"] == 1
    residents = tables["residents"].set_index("resident")
    assert residents.loc["ana", "frames_per_hour"] == 1.5 and residents.loc["ben", "to_do"] == 14
    assert tables["quality_by_proposer"].set_index("proposer").loc["florence-sam2", "mean_tip_px"] == 5.0
    assert tables["agreement_by_pair"].iloc[0]["mean_iou"] == 0.875
    downloads = out[1 + len(CHARTS) + len(SHOWN):-1]
    with open(downloads[0]) as fh:  # videos.csv
        assert fh.read().splitlines()[1].startswith("Suturing_B001,4,8,5,1,1,1,1,1,37.5,N/B/easy")
    assert len(out[-1]) == len(TABLES)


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
    assert len(fn.outputs) == 1 + len(CHARTS) + 2 * len(SHOWN) + 1


def test_totals_without_human_labels():
    report = {"totals": {"done_pct": 0.0, "videos": 0, "frames": 0, "frames_done": 0, "labels": 0, "to_do": 0,
                         "corrected": 0, "accepted": 0, "rejected": 0, "absent": 0},
              "quality": {"overall": []}, "agreement": {"overall": []}}
    assert totals_markdown(report) == ("**0.0% done** — 0 videos, 0 / 0 frames done, 0 labels: 0 to do "
                                       "(0 corrected, not yet accepted), 0 accepted, 0 rejected, 0 absent")
