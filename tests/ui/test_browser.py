"""The real server on a free port, driven by Debian's chromium through Playwright.

Screenshots land in ``artifacts/ui/``. Each test uses its own frames so they can share
one server and store.
"""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.videos import get_video
from tests.curate.builders import PASSWORD, label_at
from tests.db import copy_db
from tests.ui.browser import (
    answer_to,
    choose_video,
    frame_index,
    jump,
    login,
    open_paint,
    overview_point,
    rendered,
    settle_overview,
    shot,
    stroke,
    trigger_id,
    wait_frame,
    wait_status,
    wait_tool,
)

pytestmark = pytest.mark.browser

B, C, D = "Suturing_B001", "Suturing_C001", "Suturing_D001"


@pytest.fixture(scope="module")
def live(ui_db: Path, tmp_path_factory: pytest.TempPathFactory):
    """(server, store) over a private copy of the populated store."""
    from labeltool.ui.server import ServerThread

    path = copy_db(ui_db, tmp_path_factory.mktemp("live") / "live.db")
    store = Store.open(f"sqlite:///{path}")
    with ServerThread(store) as srv:
        yield srv, store
    store.close()


@pytest.fixture
def page_for(live, browser):
    """``page_for(user)`` → a logged-in page in a fresh browser context."""
    srv, _ = live
    contexts = []

    def _open(user: str):
        ctx = browser.new_context(viewport={"width": 1600, "height": 1000})
        contexts.append(ctx)
        page = ctx.new_page()
        page.requests_seen = []
        page.on("request", lambda r: page.requests_seen.append(r.url))
        login(page, srv.url, user, PASSWORD)
        return page

    yield _open
    for ctx in contexts:
        ctx.close()




def test_resident_paints_erases_sets_tip_accepts_navigates_and_reloads(live, page_for):
    srv, store = live
    page = page_for("rita")
    shot(page, "01_resident_queue")
    choose_video(page, "Suturing_B001")
    jump(page, 4)
    before = label_at(store, B, 4, "left")
    ys, xs = np.nonzero(before.mask)
    shot(page, "02_frame_4")

    # brush: a stroke across empty background far from the tools
    open_paint(page, "b")
    shot(page, "03_paint_tab")
    stroke(page, [(300, 330), (360, 330), (420, 330)])
    msg = wait_status(page, r"left mask · saved")
    shot(page, "04_after_brush")
    painted = label_at(store, B, 4, "left")
    assert painted.mask[328:333, 310:410].mean() > 0.9, msg
    assert painted.status is LabelStatus.CORRECTED and painted.author == "rita"

    # eraser: rub out part of the painted stroke
    page.keyboard.press("e")
    wait_tool(page, "Erase")
    v_before = painted.version
    stroke(page, [(340, 320), (340, 340)], steps=6)
    page.wait_for_function("(v) => document.querySelector('#lt-chip-left').innerText.includes('v' + v)",
                           arg=v_before + 1, timeout=20_000)
    erased = label_at(store, B, 4, "left")
    assert erased.mask[326:335, 337:344].mean() < 0.2 and erased.mask[328:333, 380:400].mean() > 0.9
    shot(page, "05_after_eraser")

    # tip: Review tab, tip mode, click on a mask pixel
    page.keyboard.press("v")
    page.keyboard.press("t")
    tx, ty = int(xs[len(xs) // 2]), int(ys[len(ys) // 2])
    page.mouse.click(*overview_point(page, tx, ty))
    wait_status(page, r"left tip · saved")
    tipped = label_at(store, B, 4, "left")
    assert abs(tipped.tip_xy[0] - tx) <= 2 and abs(tipped.tip_xy[1] - ty) <= 2
    assert "tip_outside_mask" not in tipped.flags

    # accept with the keyboard
    page.keyboard.press("a")
    wait_status(page, r"left accepted · saved")
    assert label_at(store, B, 4, "left").status is LabelStatus.ACCEPTED
    shot(page, "06_accepted")

    # navigate: next and previous
    page.keyboard.press("n")
    wait_frame(page, 5)
    page.keyboard.press("p")
    wait_frame(page, 4)

    # reload: the page shows exactly what was stored, and undo still works
    page.reload()
    page.wait_for_selector("#lt-frameno", timeout=60_000)
    choose_video(page, "Suturing_B001")
    jump(page, 4)
    stored = label_at(store, B, 4, "left")
    chip = page.inner_text("#lt-chip-left")
    assert "accepted" in chip and f"v{stored.version}" in chip and "human" in chip
    shot(page, "07_after_reload")
    page.keyboard.press("Control+z")
    wait_status(page, r"undo: left accept")
    assert label_at(store, B, 4, "left").status is LabelStatus.CORRECTED
    assert all(u.startswith(srv.url) or u.startswith(("data:", "blob:")) for u in page.requests_seen), \
        [u for u in page.requests_seen if not u.startswith(srv.url)]


def test_second_context_editing_the_same_label_gets_the_conflict_message(live, page_for):
    _, store = live
    a, b = page_for("rita"), page_for("eve")
    for page in (a, b):
        choose_video(page, "Suturing_C001")
        jump(page, 9)
        page.keyboard.press("2")  # the right tool
        page.wait_for_function("() => document.querySelector('#lt-tool input[value=right]').checked")
    v0 = label_at(store, C, 9, "right").version
    a.keyboard.press("t")
    ys, xs = np.nonzero(label_at(store, C, 9, "right").mask)
    a.mouse.click(*overview_point(a, int(xs[0]), int(ys[0])))
    wait_status(a, r"right tip · saved")
    b.keyboard.press("a")
    text = wait_status(b, r"not saved")
    shot(b, "08_conflict_second_context")
    assert "changed by rita" in text and "Showing the current version" in text and "not saved" in text
    stored = label_at(store, C, 9, "right")
    assert stored.version == v0 + 1 and stored.status is LabelStatus.CORRECTED and stored.author == "rita"
    assert f"v{stored.version}" in b.inner_text("#lt-chip-right")  # the current version is shown
    b.keyboard.press("a")  # now on the current version: accepted
    wait_status(b, r"right accepted · saved")
    assert label_at(store, C, 9, "right").status is LabelStatus.ACCEPTED


def test_resident_cannot_open_another_residents_video(live, page_for):
    srv, store = live
    page = page_for("rita")
    page.click("#lt-video input")
    options = page.get_by_role("option").all_inner_texts()
    page.keyboard.press("Escape")
    assert any("Suturing_B001" in o for o in options) and not any("Suturing_D001" in o for o in options)
    assert not page.get_by_role("tab", name="Dashboard").is_visible()
    # A direct API call for that video with rita's cookie gets no frame of it.
    d_id = store.read(lambda s: get_video(s, D).id)
    resp = page.request.post(f"{srv.url}/gradio_api/run/video",
                             data=json.dumps({"data": [d_id, "left", {"active": False, "entries": []}]}),
                             headers={"content-type": "application/json"})
    body = resp.text()
    assert resp.status != 200 or "not assigned to you" in body, body[:400]
    assert "frame.png" not in body and ".jpeg" not in body and "Suturing_D001" not in body, body[:400]
    shot(page, "09_resident_dropdown")


def test_refine_then_an_immediate_jump_ends_on_the_jumped_to_frame(live, page_for):
    """Refine (GrabCut, the slowest action) then a jump at once: the page ends on the jumped-to
    frame and the refine is saved on the frame it was for (the event-order guard must neither
    drop the jump's answer nor let the refine's redraw frame 6; see tests/ui/test_screen.py)."""
    srv, store = live
    page = page_for("rita")
    choose_video(page, "Suturing_B001")
    jump(page, 6)
    ys, xs = np.nonzero(label_at(store, B, 6, "left").mask)
    page.keyboard.press("+")
    page.mouse.click(*overview_point(page, float(xs[len(xs) // 2]), float(ys[len(ys) // 2])))
    wait_status(page, r"press Refine")
    refine, go = trigger_id(page, "lt-refine"), trigger_id(page, "lt-jump-go")
    with page.expect_response(answer_to(refine, n_inputs=1), timeout=60_000) as refreshed, \
            page.expect_response(answer_to(refine, n_inputs=4), timeout=60_000) as refined, \
            page.expect_response(answer_to(go), timeout=60_000) as jumped:
        page.keyboard.press("f")
        page.locator("#lt-jump input").fill("9")
        page.click("#lt-jump-go")
    assert refined.value.ok and jumped.value.ok and refreshed.value.ok  # every answer has arrived...
    assert "mask refined (grabcut)" in refined.value.text()
    assert label_at(store, B, 6, "left").status is LabelStatus.CORRECTED  # ...the refine saved on frame 6...
    rendered(page)
    assert frame_index(page) == 9 and "9" in page.inner_text("#lt-header")  # ...and the page shows frame 9
    # accepting the frame saves at once; the queue and progress bar follow in their own refresh
    done = int(page.get_attribute("#lt-progress", "data-done"))
    page.keyboard.press("Shift+A")
    page.wait_for_function(
        "(d) => { const p = document.querySelector('#lt-progress');"
        " return p && Number(p.dataset.done) === d + 1 && !document.querySelector('#lt-queue tr[data-frame=\"9\"]'); }",
        arg=done, timeout=20_000,
    )
    assert label_at(store, B, 9, "left").status is LabelStatus.ACCEPTED


def test_lead_sees_every_video_and_the_dashboard_tab(live, page_for):
    page = page_for("leo")
    page.click("#lt-video input")
    options = page.get_by_role("option").all_inner_texts()
    page.locator("#lt-video input").blur()  # closes the list (Escape does not)
    page.get_by_role("option").first.wait_for(state="hidden")  # the next click reaches the queue, not the list
    assert sum(1 for o in options if "Suturing_" in o) == 3
    assert page.get_by_role("tab", name="Dashboard").is_visible()
    # a click on a queue row opens that frame (through the jump box: one ordinary jump event)
    row = page.locator("#lt-queue tr[data-frame]").nth(2)
    target = int(row.get_attribute("data-frame"))
    with page.expect_response(answer_to(trigger_id(page, "lt-jump-go")), timeout=60_000):
        row.click()
    wait_frame(page, target)
    shot(page, "10_lead_view")


def test_stale_session_shows_a_clear_message_and_saves_nothing(live, page_for):
    _, store = live
    page = page_for("remy")
    idx = int(page.get_attribute("#lt-frameno", "data-frame"))
    name = page.inner_text("#lt-header").split("\n")[0]
    before = label_at(store, name, idx, "left")
    page.context.request.get(f"{live[0].url}/logout")  # the session is revoked server-side
    page.keyboard.press("a")
    page.wait_for_selector("#lt-session-banner", timeout=20_000)
    assert "session has expired" in page.inner_text("#lt-session-banner")
    after = label_at(store, name, idx, "left")
    assert (after.version, after.status) == (before.version, before.status)
    shot(page, "11_stale_session")


@pytest.mark.parametrize(
    "method, path",
    [
        ("GET", "/"), ("GET", "/config"), ("GET", "/gradio_api/info"), ("GET", "/theme.css"),
        ("GET", "/gradio_api/file=/etc/passwd"), ("GET", "/gradio_api/heartbeat/abc"),
        ("GET", "/gradio_api/startup-events"), ("GET", "/manifest.json"), ("GET", "/gradio_api/upload_progress"),
        ("POST", "/gradio_api/queue/join"), ("POST", "/gradio_api/run/video"), ("POST", "/gradio_api/upload"),
        ("POST", "/gradio_api/call/video"), ("POST", "/gradio_api/reset"), ("POST", "/login/../gradio_api/run/video"),
    ],
)
def test_unauthenticated_http_requests_reach_nothing(live, method, path):
    srv, _ = live
    for cookie in (None, "labeltool_session=forged-token"):
        req = urllib.request.Request(f"{srv.url}{path}", method=method, data=b"{}" if method == "POST" else None)
        if cookie:
            req.add_header("Cookie", cookie)
        req.add_header("Content-Type", "application/json")
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req, timeout=10)
        assert err.value.code == 401, (path, err.value.code)
        assert b"log in again at /login" in err.value.read()


def test_gradio_itself_refuses_without_a_session(live):
    """The second lock: the mounted Gradio app (behind the gate) has its own auth_dependency."""
    from starlette.routing import Mount
    from starlette.testclient import TestClient

    srv, _ = live
    gradio_app = next(r.app for r in srv.app.routes if isinstance(r, Mount))
    client = TestClient(gradio_app)
    for path in ("/config", "/gradio_api/info", "/"):
        assert client.get(path).status_code == 401, path
    assert client.post("/gradio_api/run/video", json={"data": [1, "left"]}).status_code == 401


def test_unauthenticated_browser_lands_on_the_login_page(live, browser):
    srv, _ = live
    ctx = browser.new_context(viewport={"width": 1200, "height": 800})
    page = ctx.new_page()
    page.goto(f"{srv.url}/")
    assert page.url.startswith(f"{srv.url}/login")
    page.fill("#username", "rita")
    page.fill("#password", "not-the-password")
    page.click("#login-submit")
    page.wait_for_selector("#login-error")
    assert "wrong user name or password" in page.inner_text("#login-error")
    shot(page, "00_login_refused")
    ctx.close()


_NETWORK: list[tuple[str, object]] = []
_WATCH = {"on": False}


def _audit(event: str, args: tuple) -> None:
    if not _WATCH["on"] or event not in ("socket.connect", "socket.getaddrinfo"):
        return
    target = args[1] if event == "socket.connect" else args[0]
    host = target[0] if isinstance(target, tuple) else target
    if isinstance(host, bytes):
        host = host.decode()
    if host not in ("127.0.0.1", "localhost", "::1", None) and not str(host).startswith("/"):
        _NETWORK.append((event, target))


def test_no_outbound_network_when_building_serving_and_loading_the_page(ui_db, tmp_path, browser):
    """Python's audit hooks see every socket the server process opens: only loopback is allowed."""
    import sys

    from labeltool.ui.server import ServerThread

    sys.addaudithook(_audit)
    path = copy_db(ui_db, tmp_path / "net.db")
    store = Store.open(f"sqlite:///{path}")
    _WATCH["on"] = True
    try:
        with ServerThread(store) as srv:
            ctx = browser.new_context()
            page = ctx.new_page()
            seen: list[str] = []
            page.on("request", lambda r: seen.append(r.url))
            login(page, srv.url, "leo", PASSWORD)
            start = frame_index(page)
            settle_overview(page, lambda: page.keyboard.press("n"))
            wait_frame(page, start + 1)
            ctx.close()
    finally:
        _WATCH["on"] = False
        store.close()
    assert _NETWORK == [], _NETWORK
    assert seen and all(u.startswith(srv.url) or u.startswith(("data:", "blob:")) for u in seen), \
        [u for u in seen if not u.startswith(srv.url)]
