"""The dashboard in the real server (`labeltool serve`'s app) driven by Debian's chromium.

A lead logs in through the /login form, opens the Dashboard tab and sees the figures computed
by hand in test_report.py; a resident has no Dashboard tab, and calling the dashboard's API
with the resident's session cookie is refused on the server. Screenshots: artifacts/review/.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import copy_db
from tests.review.builders import PASSWORDS

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "review"


def _serve(db: Path, tmp_path_factory: pytest.TempPathFactory):
    from labeltool.ui.server import ServerThread

    store = Store.open(f"sqlite:///{copy_db(db, tmp_path_factory.mktemp('live') / 'live.db')}")
    with ServerThread(store) as srv:
        yield srv
    store.close()


@pytest.fixture(scope="module")
def server(review_db: Path, tmp_path_factory: pytest.TempPathFactory):
    yield from _serve(review_db, tmp_path_factory)


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"{CHROMIUM} is missing: install Debian's chromium (make sysdeps)")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def effort_server(effort_db: Path, tmp_path_factory: pytest.TempPathFactory):
    yield from _serve(effort_db, tmp_path_factory)


@pytest.fixture
def page_for(server, browser):
    yield from _pages(server, browser)


@pytest.fixture
def effort_page_for(effort_server, browser):
    yield from _pages(effort_server, browser)


def _pages(server, browser):
    contexts = []

    def _open(user: str):
        ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
        contexts.append(ctx)
        page = ctx.new_page()
        page.goto(f"{server.url}/")
        page.wait_for_selector("#username")
        page.fill("#username", user)
        page.fill("#password", PASSWORDS[user])
        page.click("#login-submit")
        page.wait_for_selector("#lt-main-tabs", timeout=60_000)
        page.wait_for_function("() => document.querySelector('#lt-user')?.innerText.length > 0", timeout=30_000)
        return page

    yield _open
    for ctx in contexts:
        ctx.close()


def shot(page, name: str) -> None:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)


def cells(page, elem_id: str) -> list[list[str]]:
    """The data rows of a gr.Dataframe as text cells (Gradio draws them as role=row / gridcell)."""
    return page.eval_on_selector(
        f"#{elem_id}",
        "el => [...el.querySelectorAll('[role=row]')].map(r => [...r.querySelectorAll('[role=gridcell]')]"
        ".map(c => c.innerText.trim())).filter(r => r.length)",
    )


def row_for(rows: list[list[str]], first: str) -> list[str]:
    matches = [r for r in rows if r and r[0] == first]
    assert matches, f"no row starting with {first!r} in {rows}"
    return matches[0]


def test_lead_sees_the_hand_computed_dashboard(page_for, tmp_path):
    page = page_for("lea")
    page.get_by_role("tab", name="Dashboard").click()
    page.wait_for_function(
        "() => /25.0% done/.test(document.querySelector('#dashboard-totals')?.innerText || '')", timeout=60_000
    )
    totals = page.inner_text("#dashboard-totals")
    assert ("2 videos, 1 / 8 frames done, 16 labels: 12 to do (1 corrected, not yet accepted), 2 accepted, "
            "1 rejected, 1 absent") in totals
    assert "mean IoU 0.5786, median IoU 0.6571, mean tip displacement 2.667 px, unchanged 25.0%" in totals
    assert "(lane 0 vs lane 1, 2 labels): mean IoU 0.875, mean tip distance 0.5 px" in totals
    # video: stratum, split, assigned, frames, frames_done, labels, to_do, corrected, accepted, rejected, absent,
    # done_pct
    videos = cells(page, "dashboard-videos")
    b = row_for(videos, "Suturing_B001")
    assert b[1] == "N/B/easy" and b[3] == "ana" and b[4:] == ["4", "1", "8", "5", "1", "1", "1", "1", "37.5"]
    assert row_for(videos, "Suturing_D001")[7:] == ["7", "0", "1", "0", "0", "12.5"]
    residents = cells(page, "dashboard-residents")
    assert row_for(residents, "ana")[1:] == ["2", "16", "13", "1", "1", "1", "1", "2", "1.5"]
    assert row_for(residents, "ben")[3] == "14"
    page.wait_for_function(  # the chart image arrives after the tables
        "() => (document.querySelector('#dashboard-progress-chart img')?.naturalWidth || 0) > 0", timeout=60_000
    )
    width = page.eval_on_selector("#dashboard-progress-chart img", "img => img.naturalWidth")
    assert width == 700  # the rendered matplotlib chart
    shot(page, "dashboard_lead_progress")
    page.get_by_text("All tables as CSV").click()
    page.click("#dashboard-csv-write")  # the CSVs are written when asked for, then the buttons appear
    page.wait_for_selector("#dashboard-videos-csv", state="visible", timeout=60_000)
    with page.expect_download() as info:
        page.click("#dashboard-videos-csv")
    csv_path = tmp_path / "videos.csv"
    info.value.save_as(csv_path)
    assert csv_path.read_text().splitlines()[1].startswith("Suturing_B001,4,8,5,1,1,1,1,1,37.5,N/B/easy")

    page.get_by_role("tab", name="Corrections").click()
    page.wait_for_selector("#dashboard-quality_by_proposer [role=gridcell]")
    proposer = row_for(cells(page, "dashboard-quality_by_proposer"), "florence-sam2")
    assert proposer[1:3] == ["1", "0.7143"] and "5" in proposer[5:7]
    assert row_for(cells(page, "dashboard-quality_by_stratum"), "N/B/easy")[1:4] == ["3", "0.5333", "0.6"]
    shot(page, "dashboard_lead_corrections")
    page.get_by_role("tab", name="Agreement").click()
    page.wait_for_selector("#dashboard-agreement_by_pair [role=gridcell]")
    assert row_for(cells(page, "dashboard-agreement_by_pair"), "ana / ben")[1:3] == ["2", "0.875"]
    page.get_by_role("tab", name="Throughput").click()
    page.wait_for_selector("#dashboard-throughput [role=gridcell]")
    assert ["ana", "2025-03-04 10:00", "2", "3"] in cells(page, "dashboard-throughput")
    shot(page, "dashboard_lead_throughput")


def test_lead_sees_effort_and_models_views(effort_page_for):
    """The scripted store of effort_builders.py: its hand-computed effort and model figures, and the charts."""
    page = effort_page_for("lea")
    page.get_by_role("tab", name="Dashboard").click()
    page.wait_for_function(
        "() => /Effort/.test(document.querySelector('#dashboard-totals')?.innerText || '')", timeout=60_000)
    assert ("Effort (10 accepted labels, 5 finished frames): 0.6 edits per accepted label, 74.0 active s per "
            "finished frame, 62.5% of proposals accepted unmodified") in page.inner_text("#dashboard-totals")
    page.get_by_role("tab", name="Effort").click()
    page.wait_for_selector("#dashboard-effort_by_proposer [role=gridcell]")
    # proposer, labels, accepted, actions, edits, edits_per_label, frames_done, active_s, active_s_per_frame,
    # proposals, unmodified, unmodified_pct, median_correction_iou
    rows = cells(page, "dashboard-effort_by_proposer")
    assert row_for(rows, "classical")[1:13] == ["6", "6", "8", "3", "0.5", "3", "130", "43.33", "6", "4", "66.67", "1"]
    assert row_for(rows, "learned")[5:13] == ["0.5", "1", "120", "60", "2", "1", "50", "0.8571"]
    assert row_for(rows, "scratch")[5:9] == ["1", "1", "180", "180"]
    assert row_for(cells(page, "dashboard-effort_by_resident"), "ben")[5:9] == ["0.75", "2", "300", "120"]
    page.wait_for_function(
        "() => (document.querySelector('#dashboard-effort-chart img')?.naturalWidth || 0) > 0", timeout=60_000)
    assert page.eval_on_selector("#dashboard-effort-chart img", "img => img.naturalWidth") == 700
    shot(page, "dashboard_lead_effort")
    page.get_by_role("tab", name="Models").click()
    page.wait_for_selector("#dashboard-models [role=gridcell]")
    # model, name, kind, created_at, train_frames, train_videos, val_frames, val_iou, val_tip_px, unseen_frames,
    # unseen_iou, unseen_tip_px, corrected, unmodified_pct, median_correction_iou, edits_per_label
    model = row_for(cells(page, "dashboard-models"), "1")
    assert model[1:3] == ["learned-1", "learned"] and model[4:9] == ["6", "1", "4", "0.91", "2.5"]
    assert model[12:16] == ["2", "50", "0.8571", "0.5"]
    page.wait_for_function(
        "() => (document.querySelector('#dashboard-models-chart img')?.naturalWidth || 0) > 0", timeout=60_000)
    shot(page, "dashboard_lead_models")


def test_resident_cannot_open_the_dashboard(page_for, server):
    page = page_for("ana")
    assert page.get_by_role("tab", name="Correct").count() == 1
    assert page.get_by_role("tab", name="Dashboard").count() == 0
    assert "31.25" not in page.inner_text("body")
    shot(page, "dashboard_resident_no_tab")
    # the same callback, called directly with the resident's session cookie, is refused
    posted = page.request.post(f"{server.url}/gradio_api/call/dashboard_refresh", data=json.dumps({"data": ["", 1]}),
                               headers={"content-type": "application/json"})
    assert posted.ok, posted.text()
    event_id = posted.json()["event_id"]
    stream = page.request.get(f"{server.url}/gradio_api/call/dashboard_refresh/{event_id}").text()
    assert "event: error" in stream and "needs the lead role; you are logged in as ana (resident)" in stream
    assert "31.25" not in stream


def test_logged_out_api_call_is_refused(server, browser):
    ctx = browser.new_context()
    try:
        r = ctx.request.post(f"{server.url}/gradio_api/call/dashboard_refresh", data=json.dumps({"data": ["", 1]}),
                             headers={"content-type": "application/json"})
        assert r.status == 401 and "not logged in" in r.text()
    finally:
        ctx.close()
