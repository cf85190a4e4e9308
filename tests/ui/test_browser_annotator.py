"""The video annotator in Debian's chromium: timeline, zoom and brush, flags, propagation confidence.

One server over a private copy of the populated store for the whole module; each test uses its
own video or frames. Screenshots land in ``artifacts/ui/``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from labeltool.curate.timeline import decode, next_low_confidence
from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.videos import get_video
from tests.curate.builders import PASSWORD, label_at
from tests.db import copy_db
from tests.ui.browser import (
    choose_video,
    editor_point,
    jump,
    open_paint,
    page_opener,
    rendered,
    shot,
    stroke,
    wait_frame,
    wait_painter,
    wait_status,
)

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
    opener, close = page_opener(browser, live[0].url, PASSWORD)
    yield opener
    close()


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


def painter(page) -> dict:
    return page.evaluate("() => window.labeltoolPainter.state()")


def test_a_stroke_at_4x_zoom_lands_on_the_pixels_under_the_cursor_and_the_zoom_stays(live, page_for):
    _, store = live
    page = page_for("rita")
    choose_video(page, C)
    jump(page, 3)
    open_paint(page, "b")
    fitted = page.locator("#lt-editor .lt-pt-stage").bounding_box()["width"]
    page.keyboard.press("z")  # 2x at the centre, and back
    assert page.evaluate("() => window.labeltoolPainter.zoom().z") == 2
    page.keyboard.press("0")
    page.mouse.move(*editor_point(page, 130, 420))
    for k in range(1, 7):  # x 1.25 at the cursor, six times (the wheel does not wait: we do)
        page.mouse.wheel(0, -100)
        page.wait_for_function("(z) => Math.abs(window.labeltoolPainter.zoom().z - z) < 1e-6", arg=1.25 ** k)
    page.keyboard.press("z")  # 3.81 -> the next level, 4x
    zoom = page.evaluate("() => window.labeltoolPainter.zoom()")
    assert zoom["z"] == 4, zoom
    assert page.locator("#lt-editor .lt-pt-stage").bounding_box()["width"] == pytest.approx(4 * fitted, rel=0.01)
    before = label_at(store, C, 3, "left")
    assert not before.mask[410:431, 100:161].any()
    stroke(page, [(110, 420), (130, 420), (150, 420)])
    wait_status(page, r"left mask · saved")
    shot(page, "22_zoomed_stroke")
    after = label_at(store, C, 3, "left").mask
    # a 10 px brush from x 110 to 150 on row 420: the pixels under the cursor, and no others
    assert after[416:425, 110:151].all(), after[410:431, 100:161].sum()
    new = after & ~before.mask
    ys, xs = np.nonzero(new)
    assert 104 <= xs.min() <= 106 and 154 <= xs.max() <= 156 and 414 <= ys.min() <= 416 and 424 <= ys.max() <= 426
    # the zoom is kept across frames, in the painter and in Review
    page.keyboard.press("n")
    wait_frame(page, 4)
    wait_painter(page)
    assert page.evaluate("() => window.labeltoolPainter.zoom().z") == 4
    page.keyboard.press("v")
    transform = page.eval_on_selector("#lt-overview img", "img => img.style.transform")
    assert "scale(4)" in transform, transform
    page.keyboard.press("0")
    assert page.eval_on_selector("#lt-overview img", "img => img.style.transform") == ""


def test_brush_size_keys_show_on_the_cursor_and_set_the_stroke_width(live, page_for):
    _, store = live
    page = page_for("rita")
    choose_video(page, C)
    jump(page, 5)
    open_paint(page, "b")
    page.keyboard.press("]")
    page.keyboard.press("]")  # 10 -> 12 -> 16 px
    assert painter(page)["size"] == 16 and "16" in page.inner_text("#lt-editor .lt-pt-size")
    x, y = editor_point(page, 320, 440)
    page.mouse.move(x, y)
    ring = page.locator("#lt-editor .lt-pt-cursor").bounding_box()
    scale = page.locator("#lt-editor .lt-pt-stage").bounding_box()["width"] / 640
    assert ring["width"] == pytest.approx(16 * scale, abs=2)  # the ring is the brush, at the zoom shown
    before = label_at(store, C, 5, "left").mask
    page.mouse.click(x, y)  # one dab
    wait_status(page, r"left mask · saved")
    dab = label_at(store, C, 5, "left").mask & ~before
    ys, xs = np.nonzero(dab)
    assert 14 <= xs.max() - xs.min() + 1 <= 18 and 14 <= ys.max() - ys.min() + 1 <= 18
    page.keyboard.press("[")
    assert painter(page)["size"] == 12


def test_ctrl_z_drops_a_stroke_being_drawn_and_undoes_the_last_saved_one(live, page_for):
    _, store = live
    page = page_for("rita")
    choose_video(page, C)
    jump(page, 6)
    open_paint(page, "b")
    v0 = label_at(store, C, 6, "left").version
    # while drawing: the stroke is dropped, nothing is sent
    page.mouse.move(*editor_point(page, 200, 430))
    page.mouse.down()
    page.mouse.move(*editor_point(page, 260, 430), steps=4)
    page.keyboard.press("Control+z")
    page.mouse.up()
    rendered(page)
    assert not painter(page)["inflight"] and label_at(store, C, 6, "left").version == v0
    # after a stroke: its save is undone on the server, and the painter shows the mask as it was
    before = label_at(store, C, 6, "left")
    stroke(page, [(200, 440), (260, 440)])
    page.keyboard.press("Control+z")  # pressed at once: waits for the stroke's answer, then undoes it
    wait_status(page, r"undo: left edit")
    wait_painter(page)
    after = label_at(store, C, 6, "left")
    assert after.rle == before.rle and after.version == v0 + 2


def test_difficult_and_occluded_are_saved_from_the_keys_and_exported(live, page_for, tmp_path):
    from labeltool.export import ExportFilters, ExportOptions, export_dataset

    _, store = live
    page = page_for("rita")
    choose_video(page, C)
    jump(page, 8)
    page.keyboard.press("d")
    wait_status(page, r"frame difficult · saved")
    assert page.locator("#lt-frame-difficult").is_visible()
    page.keyboard.press("o")
    wait_status(page, r"left occluded · saved")
    assert "occluded" in page.inner_text("#lt-chips, #lt-header")
    page.keyboard.press("Shift+A")
    wait_status(page, r"frame accepted · saved")
    page.wait_for_function("() => { const c = document.querySelector('#lt-timeline-data .lt-tl-data');"
                           " return c && c.dataset.cells.substr(32, 2) === 'Dd'; }")  # occluded left, done
    left = label_at(store, C, 8, "left")
    assert left.occluded and left.visible is False and left.flags["difficult"] and left.status is LabelStatus.ACCEPTED
    result = export_dataset(store, tmp_path / "coco", fmt="coco", options=ExportOptions(progress=False),
                            filters=ExportFilters(videos=(C,), split_all="train"))
    assert result.manifest["difficult_frames"] == [f"train/{C}_000008"]
    coco = json.loads((result.out / "annotations" / "instances_train.json").read_text())
    (ann,) = [a for a in coco["annotations"] if a["tool"] == "left"]
    assert ann["occluded"] is True and ann["keypoints"][2] == (1 if left.tip_xy else 0)


def _confidences(store: Store, frames: range) -> dict[int, float | None]:
    return {i: label_at(store, C, i, "left").flags.get("propagation_confidence") for i in frames}


def test_propagation_shows_a_confidence_per_frame_and_stops_early_below_the_threshold(live, page_for):
    from labeltool.curate.timeline import PROPAGATED

    _, store = live
    page = page_for("rita")
    choose_video(page, C)
    jump(page, 14)
    page.fill("#lt-prop-n input", "5")
    page.fill("#lt-prop-min input", "0")
    page.click("#lt-propagate")
    text = wait_status(page, r"propagated to 5 frames \(dis-optical-flow.*lowest confidence")
    conf = _confidences(store, range(15, 20))
    assert all(c is not None and 0.0 <= c <= 1.0 for c in conf.values()), conf
    lowest = float(text.split("lowest confidence ")[1][:4])
    assert lowest == pytest.approx(min(conf.values()), abs=0.006)
    page.wait_for_function(  # the timeline marks the propagated frames once the queue refresh lands
        "() => { const c = document.querySelector('#lt-timeline-data .lt-tl-data').dataset.cells;"
        " return [15, 16, 17, 18, 19].every(f => parseInt(c[f * 4 + 3], 16) & 8); }", timeout=20_000)
    strip = decode(cells(page))
    assert all(strip[i].marks & PROPAGATED for i in range(15, 20))
    assert not strip[14].marks & PROPAGATED
    jump(page, 17)  # the chip of a propagated label says where it came from and how sure it is
    page.wait_for_function("() => document.querySelector('#lt-propagated-left')", timeout=20_000)
    assert page.inner_text("#lt-propagated-left") == f"propagated from 14 · confidence {conf[17]:.2f}"
    jump(page, 14)

    # a threshold between the first and the last frame's confidence: the run stops where it falls below
    values = [conf[i] for i in range(15, 20)]
    threshold = round((values[0] + values[-1]) / 2, 4) if values[0] - values[-1] > 1e-3 else min(1.0, values[0] + 1e-3)
    stop = next(i for i in range(15, 20) if conf[i] < threshold)
    page.fill("#lt-prop-min input", str(threshold))
    page.click("#lt-propagate")
    text = wait_status(page, rf"stopped at frame {stop}: confidence")
    assert "below" in text and "drift" in text
    rendered(page)
    shot(page, "24_propagation_stopped")
    runs = store.read(lambda s: _last_propagate_params(s))
    assert runs["stopped"] == "low confidence" and runs["min_confidence"] == pytest.approx(threshold)


def _last_propagate_params(session) -> dict:
    from sqlalchemy import select

    from labeltool.store.models import Run

    run = session.scalars(select(Run).where(Run.proposer == "propagate").order_by(Run.id.desc())).first()
    return dict(run.params)


def test_cancel_on_the_page_stops_a_running_propagation_and_keeps_what_it_did(live, page_for):
    from tests.ui.browser import answer_to, trigger_id

    _, store = live
    page = page_for("remy")  # D001: no other test of this module touches it
    choose_video(page, "Suturing_D001")
    jump(page, 0)
    page.fill("#lt-prop-n input", "29")
    page.fill("#lt-prop-min input", "0")
    cancel = trigger_id(page, "lt-propagate-cancel")
    page.click("#lt-propagate")
    said = ""
    for _ in range(50):  # the Cancel button's answer says whether a run was there to stop
        with page.expect_response(answer_to(cancel), timeout=20_000) as answer:
            page.click("#lt-propagate-cancel")
        said = json.dumps(answer.value.json())
        if "cancelling the propagation" in said:
            break
    assert "cancelling the propagation" in said, said
    text = wait_status(page, r"stopped at frame \d+: cancelled", timeout_ms=60_000)
    stopped = int(text.split("stopped at frame ")[1].split(":")[0])
    assert 1 <= stopped < 29
    sources = [label_at(store, "Suturing_D001", i, "left").source for i in range(1, 29)]
    assert all(s == "propagate" for s in sources[:stopped - 1]) and all(s != "propagate" for s in sources[stopped - 1:])
