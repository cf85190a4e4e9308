"""The correction UI and the lead dashboard on a PostgreSQL store.

The PostgreSQL store holds what the UI tests' SQLite store holds (``populate`` from
tests/ui/conftest.py over the same ingested synthetic videos). At callback level one
correction session (log-in, open a frame, save a tip, a conflict from a second session,
undo, the dashboard) runs on both engines and must show the same; in the real browser the
same steps run against ``ServerThread`` over PostgreSQL, and the tip-save latency is
measured on both engines in the same run.
"""

from __future__ import annotations

import html
import statistics
import time

import numpy as np
import pytest

from labeltool.store import Store
from labeltool.store.videos import get_video
from labeltool.ui.dashboard import dashboard_outputs
from labeltool.ui.handlers import UiHandlers
from tests.curate.builders import PASSWORD, label_at, stored_label
from tests.db import copy_db
from tests.reliability.faults import clone_database
from tests.ui.browser import choose_video, jump, login, overview_point, settle_overview, shot, wait_status
from tests.ui.requests import ImageClick, request_for

C = "Suturing_C001"  # rita's video (lane 0); eve (engineer) sees every video in lane 0
LATENCY_FRAMES = range(10, 16)
VOLATILE = {"active_hours", "frames_per_hour", "hour"}  # from the wall clock of each run


def correction_session(store: Store) -> dict:
    """Log-in, open, save, conflict, undo, accept, dashboard: what each step showed (and asserts)."""
    h = UiHandlers(store)
    rita, eve, leo = (request_for(store, name) for name in ("rita", "eve", "leo"))  # each log-in writes a session
    vid = store.read(lambda s: get_video(s, C).id)
    page_a, page_b = h._open(rita, vid, 9, "right", None), h._open(eve, vid, 9, "right", None)
    assert page_a.view.versions == page_b.view.versions and "frame 9 / 29" in page_a.header
    before = stored_label(store, vid, 9, "right")
    ys, xs = np.nonzero(before.mask)
    x, y = int(xs[len(xs) // 3]), int(ys[len(ys) // 3])

    tip = h.on_click(page_a.view, "right", "Set tip", [], None, ImageClick(x, y), rita)
    assert "right tip · saved" in tip.status and stored_label(store, vid, 9, "right").tip_xy == (x, y)
    conflict = h.on_status(page_b.view, "right", None, "accepted", eve)  # eve still shows v1
    text = html.unescape(conflict.status)
    assert "not saved: the right label was changed by rita meanwhile" in text, text
    assert conflict.view.versions["right"] == before.version + 1  # the current version is shown
    undo = h.on_undo(tip.view, "right", None, rita)
    assert "undo: right tip" in undo.status and stored_label(store, vid, 9, "right").tip_xy == before.tip_xy
    again = h._open(eve, vid, 9, "right", None)
    accepted = h.on_status(again.view, "right", None, "accepted", eve)
    assert "right accepted · saved" in accepted.status
    final = stored_label(store, vid, 9, "right")
    assert (final.version, final.status.value, final.author) == (before.version + 3, "accepted", "eve")

    outputs = dashboard_outputs(store, leo)  # (totals, the page line, the tables)
    tables = [t.drop(columns=[c for c in t.columns if c in VOLATILE]).to_dict("records") for t in outputs[2:11]]
    return {"statuses": [html.unescape(s.status) for s in (tip, conflict, undo, accepted)],
            "dashboard": outputs[0], "tables": tables}


def test_a_correction_session_on_postgresql_shows_what_it_shows_on_sqlite(ui_store, pg_ui_store):
    assert pg_ui_store.dialect == "postgresql" and ui_store.dialect == "sqlite"
    pg = correction_session(pg_ui_store)
    sq = correction_session(ui_store)
    assert "1 accepted" in pg["dashboard"] and "Corrections** (first proposal vs human, 1 labels)" in pg["dashboard"]
    assert pg == sq


# -- the real server and browser -------------------------------------------------------------
@pytest.fixture(scope="module")
def servers(pg_server, pg_ui_url, ui_db, tmp_path_factory):
    """``{"sqlite": (server, store), "postgresql": (server, store)}``: the UI over private copies."""
    from labeltool.ui.server import ServerThread

    stores = {"sqlite": Store.open(f"sqlite:///{copy_db(ui_db, tmp_path_factory.mktemp('live-sq') / 'ui.db')}"),
              "postgresql": Store.open(clone_database(pg_server, pg_ui_url))}
    threads = {k: ServerThread(s).start() for k, s in stores.items()}
    yield {k: (threads[k], stores[k]) for k in stores}
    for k in stores:
        threads[k].stop()
        stores[k].close()


def _page(browser, url: str, user: str):
    page = browser.new_context(viewport={"width": 1600, "height": 1000}).new_page()
    login(page, url, user, PASSWORD)
    return page


@pytest.mark.browser
def test_browser_log_in_save_conflict_undo_and_dashboard_on_postgresql(servers, browser):
    srv, store = servers["postgresql"]
    a, b = _page(browser, srv.url, "rita"), _page(browser, srv.url, "eve")
    for page in (a, b):
        choose_video(page, C)
        settle_overview(page, lambda p=page: jump(p, 9))
        settle_overview(page, lambda p=page: p.keyboard.press("2"))  # the right tool
        assert page.is_checked("#lt-tool input[value=right]")
    before = label_at(store, C, 9, "right")
    ys, xs = np.nonzero(before.mask)
    a.keyboard.press("t")
    a.mouse.click(*overview_point(a, int(xs[0]), int(ys[0])))
    wait_status(a, r"right tip · saved")
    assert label_at(store, C, 9, "right").version == before.version + 1
    b.keyboard.press("a")
    text = wait_status(b, r"not saved")
    shot(b, "30_postgresql_conflict")
    assert "changed by rita" in text and f"v{before.version + 1}" in b.inner_text("#lt-chip-right")
    a.keyboard.press("Control+z")
    wait_status(a, r"undo: right tip")
    undone = label_at(store, C, 9, "right")
    assert undone.tip_xy == before.tip_xy and undone.version == before.version + 2
    a.keyboard.press("a")
    wait_status(a, r"right accepted · saved")

    lead = _page(browser, srv.url, "leo")
    lead.get_by_role("tab", name="Dashboard").click()
    lead.wait_for_function(
        "() => /% done/.test(document.querySelector('#dashboard-totals')?.innerText || '')", timeout=60_000)
    totals = lead.inner_text("#dashboard-totals")
    shot(lead, "31_postgresql_dashboard")
    assert "3 videos" in totals and "(0 corrected, not yet accepted), 1 accepted, 0 rejected" in totals, totals
    assert "Corrections (first proposal vs human, 1 labels): mean IoU 1.0" in totals, totals
    for page in (a, b, lead):
        page.context.close()


@pytest.mark.browser
def test_browser_tip_save_latency_postgresql_vs_sqlite(servers, browser, record_property):
    """Click → "tip · saved" on the page, over the same frames of each engine's copy (p50)."""
    p50 = {}
    for engine, (srv, store) in servers.items():
        page = _page(browser, srv.url, "rita")
        choose_video(page, C)
        page.keyboard.press("t")
        times = []
        for index in LATENCY_FRAMES:
            settle_overview(page, lambda: jump(page, index))  # noqa: B023 - called at once
            ys, xs = np.nonzero(label_at(store, C, index, "left").mask)
            point = overview_point(page, int(xs[len(xs) // 2]), int(ys[len(ys) // 2]))
            t0 = time.perf_counter()
            page.mouse.click(*point)
            wait_status(page, r"left tip · saved")
            times.append(time.perf_counter() - t0)
        assert all(label_at(store, C, i, "left").author == "rita" for i in LATENCY_FRAMES)
        p50[engine] = statistics.median(times)
        record_property(f"tip_save_p50_s_{engine}", round(p50[engine], 3))
        page.context.close()
    print(f"\nbrowser tip-save p50: sqlite {p50['sqlite'] * 1000:.0f} ms, postgresql {p50['postgresql'] * 1000:.0f} ms")
    assert p50["postgresql"] < 2.0 and p50["sqlite"] < 2.0
