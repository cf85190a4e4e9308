"""Gold frames in Debian's chromium: a resident labels one without seeing the reference, a lead sees the score.

One server over a private copy of the populated store; leo (lead) has made frame 7 of B001 a
reference (the ground-truth masks, accepted) and marked it gold. Screenshots in ``artifacts/ui/``.
"""

from __future__ import annotations

import json
import urllib.request
from pathlib import Path

import pytest

from labeltool.curate import actions
from labeltool.curate.gold import gold_lane, mark_gold
from labeltool.curate.timeline import GOLD, decode
from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.videos import get_video
from tests.curate.builders import PASSWORD
from tests.db import copy_db
from tests.ui.browser import choose_video, jump, page_opener, shot, wait_frame, wait_status

pytestmark = pytest.mark.browser

B = "Suturing_B001"
GOLD_FRAME = 7


@pytest.fixture(scope="module")
def live(ui_db: Path, synth_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    from labeltool.curate.users import SessionUser
    from labeltool.store.users import list_users
    from labeltool.synth import load_ground_truth
    from labeltool.ui.server import ServerThread

    store = Store.open(f"sqlite:///{copy_db(ui_db, tmp_path_factory.mktemp('gold') / 'live.db')}")
    users = {u.name: SessionUser(id=u.id, name=u.name, role=u.role) for u in store.read(list_users)}
    vid = store.read(lambda s: get_video(s, B).id)
    gt = load_ground_truth(synth_dir, B)
    view = actions.load_view(store, users["leo"], vid, GOLD_FRAME)
    for ti, tool in enumerate(("left", "right")):
        actions.save_mask(store, users["leo"], vid, GOLD_FRAME, tool, view.versions[tool], gt.mask(view.source_index, ti))
    view = actions.load_view(store, users["leo"], vid, GOLD_FRAME)
    actions.set_frame_status(store, users["leo"], vid, GOLD_FRAME, view.versions, "accepted")
    mark_gold(store, B, [GOLD_FRAME], added_by="leo")
    with ServerThread(store) as srv:
        yield srv, store, users, vid
    store.close()


@pytest.fixture
def page_for(live, browser):
    opener, close = page_opener(browser, live[0].url, PASSWORD)
    yield opener
    close()


def _cells(page) -> str:
    return page.get_attribute("#lt-timeline-data .lt-tl-data", "data-cells")


def test_a_resident_is_scored_against_gold_without_seeing_it(live, page_for):
    from labeltool.store.labels import get_label
    from labeltool.store.videos import get_frame

    srv, store, users, vid = live
    page = page_for("rita")
    choose_video(page, B)
    jump(page, GOLD_FRAME)
    chips = page.inner_text("#lt-header")
    # what rita sees on the gold frame: the machine's proposal at version 0, not leo's accepted reference
    assert "test-fixture" in chips and "v0" in chips and "human" not in chips, chips
    cell = decode(_cells(page))[GOLD_FRAME]
    assert not cell.marks & GOLD and cell.left == "t" and cell.right == "t"  # unmarked, to do
    assert not page.locator("#lt-mark-gold").is_visible()
    assert "gold" not in page.inner_text("body").lower()
    shot(page, "30_gold_as_resident")

    page.keyboard.press("Shift+A")  # she accepts the proposal as it is (dilated and shifted: wrong)
    wait_status(page, r"frame accepted · saved")
    page.wait_for_function(
        "(f) => document.querySelector('#lt-timeline-data .lt-tl-data').dataset.cells.substr(f * 4, 2) === 'dd'",
        arg=GOLD_FRAME, timeout=20_000)

    def _labels(session):
        frame = get_frame(session, vid, GOLD_FRAME)
        return (get_label(session, frame.id, "left", 0), get_label(session, frame.id, "left", gold_lane(users["rita"].id)))

    reference, mine = store.read(_labels)
    assert reference.status is LabelStatus.ACCEPTED and reference.author == "leo"  # untouched
    assert mine.status is LabelStatus.ACCEPTED and mine.author == "rita"

    # leo sees her score, the frame she got wrong, and its link opens the frame
    lead = page_for("leo")
    lead.get_by_role("tab", name="Dashboard").click()
    lead.get_by_role("tab", name="Gold").click()
    lead.wait_for_selector("#dashboard-gold-residents", timeout=60_000)
    summary = lead.inner_text("#dashboard-gold-residents")
    assert "rita" in summary and "2" in summary, summary
    wrong = lead.locator("#dashboard-gold-wrong tr").all_inner_texts()
    assert any("rita" in row and B in row and f"\t{GOLD_FRAME}\t" in row for row in wrong), wrong
    href = lead.get_attribute("#dashboard-gold-wrong a.lt-gold-link", "href")
    assert href == f"/?video={vid}&frame={GOLD_FRAME}"
    shot(lead, "31_gold_dashboard")
    lead.goto(f"{srv.url}{href}")
    wait_frame(lead, GOLD_FRAME)
    assert "human" in lead.inner_text("#lt-header")  # the lead's view: the reference
    lead.wait_for_function(
        "(f) => { const c = document.querySelector('#lt-timeline-data .lt-tl-data');"
        " return c && (parseInt(c.dataset.cells[f * 4 + 3], 16) & 2); }", arg=GOLD_FRAME, timeout=20_000)


def _gradio_call(url: str, api: str, cookie: str) -> str:
    """Call a named Gradio endpoint over HTTP; returns the event stream's text."""
    req = urllib.request.Request(f"{url}/gradio_api/call/{api}", data=json.dumps({"data": []}).encode(),
                                 headers={"Content-Type": "application/json", "Cookie": cookie}, method="POST")
    with urllib.request.urlopen(req, timeout=30) as resp:
        event = json.loads(resp.read())["event_id"]
    req = urllib.request.Request(f"{url}/gradio_api/call/{api}/{event}", headers={"Cookie": cookie})
    with urllib.request.urlopen(req, timeout=60) as resp:
        return resp.read().decode()


def test_a_resident_cannot_read_gold_scores_or_labels_through_the_api(live):
    from labeltool.curate.login import login as log_in

    srv, store, users, vid = live
    rita = f"labeltool_session={log_in(store, 'rita', PASSWORD)[0]}"
    leo = f"labeltool_session={log_in(store, 'leo', PASSWORD)[0]}"
    for api in ("dashboard_gold", "dashboard_refresh"):
        answer = _gradio_call(srv.url, api, rita)
        assert "event: error" in answer, answer
        assert "gold frame" not in answer and "mean_iou" not in answer and "dashboard-gold" not in answer
    assert "event: complete" in (lead := _gradio_call(srv.url, "dashboard_gold", leo)) and "1 gold frame(s)" in lead
