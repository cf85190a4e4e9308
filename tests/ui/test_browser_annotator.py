"""The video annotator in Debian's chromium: timeline, zoom and brush, flags, propagation confidence.

One server over a private copy of the populated store for the whole module; each test uses its
own video or frames. Screenshots land in ``artifacts/ui/``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from labeltool.curate.timeline import decode, next_low_confidence
from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.videos import get_video
from tests.curate.builders import PASSWORD, label_at
from tests.db import copy_db
from tests.ui.browser import choose_video, jump, login, rendered, shot, wait_frame

pytestmark = pytest.mark.browser

B, C = "Suturing_B001", "Suturing_C001"
LOW = (22, 26)  # frames of B001 given a hopeless proposal: low confidence on the timeline


def _hopeless_proposals(store: Store) -> None:
    from labeltool.record import LabelRecord
    from labeltool.store.labels import apply_proposal
    from labeltool.store.runs import add_run
    from labeltool.store.videos import get_frame

    def _tx(session) -> None:
        run = add_run(session, proposer="hopeless", code_version="test")
        vid = get_video(session, B).id
        for index in LOW:
            frame = get_frame(session, vid, index)
            for tool in ("left", "right"):
                cur = label_at(store, B, index, tool)
                rec = LabelRecord.from_mask(cur.mask, tool=tool, score=0.02, source="hopeless",
                                            flags={"iou_prev": 0.1})
                apply_proposal(session, rec, frame_id=frame.id, run_id=run.id)

    store.write(_tx)


@pytest.fixture(scope="module")
def live(ui_db: Path, tmp_path_factory: pytest.TempPathFactory):
    from labeltool.ui.server import ServerThread

    store = Store.open(f"sqlite:///{copy_db(ui_db, tmp_path_factory.mktemp('annotator') / 'live.db')}")
    _hopeless_proposals(store)
    with ServerThread(store) as srv:
        yield srv, store
    store.close()


@pytest.fixture
def page_for(live, browser):
    srv, _ = live
    contexts = []

    def _open(user: str):
        ctx = browser.new_context(viewport={"width": 1600, "height": 1000})
        contexts.append(ctx)
        page = ctx.new_page()
        login(page, srv.url, user, PASSWORD)
        return page

    yield _open
    for ctx in contexts:
        ctx.close()


def timeline(page) -> dict:
    return page.evaluate("() => window.labeltoolTimeline.state()")


def wait_timeline(page, video_id: int, n: int) -> None:
    page.wait_for_function(
        "([v, n]) => { const s = window.labeltoolTimeline && window.labeltoolTimeline.state();"
        " return s && s.video == String(v) && s.n === n && s.width > 100; }", arg=[video_id, n], timeout=30_000)


def cells(page) -> str:
    return page.get_attribute("#lt-timeline-data .lt-tl-data", "data-cells")


def timeline_point(page, frame: int, band: str = "left") -> tuple[float, float]:
    """Screen position of a frame's cell on the timeline canvas (the middle of its columns)."""
    x0, x1 = page.evaluate("(f) => window.labeltoolTimeline.columnsOf(f)", frame)
    bb = page.locator("#lt-timeline canvas").bounding_box()
    y = {"left": 12, "right": 26}[band]
    return bb["x"] + (x0 + x1) / 2, bb["y"] + y


def test_timeline_click_and_drag_jump_and_a_save_repaints_only_its_cell(live, page_for):
    srv, store = live
    page = page_for("rita")
    choose_video(page, B)
    wait_timeline(page, store.read(lambda s: get_video(s, B).id), 30)
    shot(page, "20_timeline")
    page.mouse.click(*timeline_point(page, 17))
    wait_frame(page, 17)
    page.wait_for_function("() => window.labeltoolTimeline.state().current === 17")
    # drag from frame 3 to frame 20: the jump happens on release
    page.mouse.move(*timeline_point(page, 3))
    page.mouse.down()
    page.mouse.move(*timeline_point(page, 12), steps=4)
    assert "frame 12" in page.inner_text("#lt-timeline .lt-tl-tip")
    page.mouse.move(*timeline_point(page, 20), steps=4)
    page.mouse.up()
    wait_frame(page, 20)

    # accept the frame: the timeline updates only the changed cell, and it turns green (done)
    before = cells(page)
    assert before[20 * 4:20 * 4 + 2] != "dd"
    page.keyboard.press("Shift+A")
    page.wait_for_function(
        "() => { const p = window.labeltoolTimeline.state().lastPaint;"
        " return p && !p.full && p.frames && p.frames.includes(20); }", timeout=20_000)
    paint = timeline(page)["lastPaint"]
    assert paint["frames"] == [20], paint
    assert cells(page)[20 * 4:20 * 4 + 2] == "dd"
    x0, x1 = page.evaluate("(f) => window.labeltoolTimeline.columnsOf(f)", 20)
    r, g, b = page.evaluate("([x, y]) => window.labeltoolTimeline.pixel(x, y)", [(x0 + x1) // 2, 12])
    assert g > r and g > b, (r, g, b)  # done is green
    assert label_at(store, B, 20, "left").status is LabelStatus.ACCEPTED


def test_low_confidence_keys_jump_to_the_next_and_previous_hard_frame(live, page_for):
    srv, store = live
    page = page_for("rita")
    choose_video(page, B)
    jump(page, 5)
    page.wait_for_function("() => window.labeltoolTimeline.state().current === 5")
    strip = decode(cells(page))
    assert [i for i, c in enumerate(strip) if c.low_confidence] == list(LOW)
    page.keyboard.press("l")
    wait_frame(page, next_low_confidence(strip, 5))
    assert next_low_confidence(strip, 5) == 22
    page.keyboard.press("l")
    wait_frame(page, 26)
    page.keyboard.press("Shift+L")
    wait_frame(page, 22)
    rendered(page)
    shot(page, "21_low_confidence")
