"""The Gradio handlers called as plain functions: real store, real gr.Request, real PNG files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from labeltool.record import LabelStatus
from labeltool.store.videos import frame_rgb
from labeltool.ui.handlers import UiHandlers
from labeltool.ui.state import EditorState, PageState
from tests.curate.builders import stored_label
from tests.ui.requests import read_png as _read_png, request_for, stroke_json

B, D = "Suturing_B001", "Suturing_D001"


@pytest.fixture
def handlers(ui_store):
    return UiHandlers(ui_store)


def _req(store, name):
    return request_for(store, name)


def _stored(store, vid, index, tool):
    return stored_label(store, vid, index, tool)


def test_load_lists_assigned_videos_sampled_first_and_hides_the_dashboard(ui_store, handlers, videos):
    screen = handlers.on_load("left", None, _req(ui_store, "rita"))
    choices = screen.videos["choices"]
    assert [c[1] for c in choices] == [videos["Suturing_C001"], videos[B]]  # C001 was picked by the sampler
    assert choices[0][0].startswith("★")
    assert screen.dashboard["visible"] is False
    assert screen.view.video_id == videos["Suturing_C001"] and _read_png(screen.overview).shape == (480, 640, 3)
    assert handlers.on_load("left", None, _req(ui_store, "leo")).dashboard["visible"] is True


def test_a_forged_state_for_someone_elses_video_shows_nothing_of_it(ui_store, handlers, videos):
    forged = PageState.from_value({"video_id": videos[D], "frame_index": 0, "frame_id": 1, "frame_count": 30,
                                   "versions": {"left": 1, "right": 1}, "lane": 0})
    req = _req(ui_store, "rita")
    for screen in (handlers.on_step(forged, "left", None, +1, req), handlers.on_jump(forged, "left", None, 3, req),
                   handlers.on_status(forged, "left", None, "accepted", req)):
        assert "not assigned to you" in screen.status
        assert screen.overview is None and screen.view is None and screen.editor is None
    assert _stored(ui_store, videos[D], 0, "left").status is LabelStatus.PROPOSED


def test_jump_and_click_refuse_bad_input_and_change_nothing(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    screen = handlers._open(req, videos[B], 3, "left", None)
    state = screen.view
    assert "frames 0..29" in handlers.on_jump(state, "left", None, 30, req).status
    assert "not a frame number" in handlers.on_jump(state, "left", None, "ten", req).status

    class Click:
        index = [700, 10]

    out = handlers.on_click(state, "left", "Add + point", [], None, Click(), req)
    assert "outside the 640x480 frame" in out.status and out.points is None
    out = handlers.on_click(state, "left", "Set tip", [], None, Click(), req)
    assert "outside the 640x480 frame" in out.status and out.view is None
    assert _stored(ui_store, videos[B], 3, "left").version == state.versions["left"]


def test_points_accumulate_and_refine_saves_a_new_mask(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    state = handlers._open(req, videos[B], 2, "left", None).view
    mask = _stored(ui_store, videos[B], 2, "left").mask
    ys, xs = np.nonzero(mask)

    class Click:
        index = [int(xs[0]) - 3, int(ys[0])]

    out = handlers.on_click(state, "left", "Add − point", [], None, Click(), req)
    assert out.points == [[float(xs[0]) - 3, float(ys[0]), 0]] and "press Refine" in out.status
    Click.index = [int(xs[len(xs) // 2]), int(ys[len(ys) // 2])]
    out = handlers.on_click(state, "left", "Add + point", out.points, None, Click(), req)
    assert len(out.points) == 2
    done = handlers.on_refine(state, "left", out.points, None, req)
    assert "mask refined (grabcut)" in done.status and done.points == []
    assert _stored(ui_store, videos[B], 2, "left").status is LabelStatus.CORRECTED


def test_clear_points_redraws_only_when_there_are_points(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    state = handlers._open(req, videos[B], 2, "left", None).view
    cleared = handlers.on_clear_points(state, "left", [[10.0, 10.0, 1]], None, req)
    assert cleared.points == [] and cleared.overview and "points cleared" in cleared.status
    # nothing to clear (Esc pressed anywhere): the frame on the page is left alone, so a late
    # answer cannot put an older frame back over a newer one
    idle = handlers.on_clear_points(state, "left", [], None, req)
    assert "no points to clear" in idle.status
    assert idle.overview is None and idle.view is None and idle.header is None and idle.points is None


def test_paint_strokes_are_saved_to_the_frame_they_were_painted_on(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    vid = videos[B]
    paint4 = handlers.on_tab(handlers._open(req, vid, 4, "left", None).view, "left", EditorState(), True, req)
    assert 'data-frame="4"' in paint4.editor and "mask.png" in paint4.editor
    mask = _stored(ui_store, vid, 4, "left").mask.copy()
    mask[300:310, 100:200] = True
    # the resident paints a stroke, but its answer only comes after she moved to frame 5
    moved = handlers.on_step(paint4.view, "left", paint4.editor_state, +1, req)
    assert moved.view.frame_index == 5 and 'data-frame="5"' in moved.editor  # the painter follows the page
    late = handlers.on_paint(stroke_json(paint4.view, "left", mask, seq=7), moved.view, "left", moved.editor_state, req)
    assert "saved your stroke on frame 4" in late.status
    v4 = _stored(ui_store, vid, 4, "left").version
    assert f'data-seq="7" data-frame-id="{paint4.view.frame_id}" data-tool="left" data-version="{v4}" ' \
           'data-saved="1"' in late.paint_ack
    assert np.array_equal(_stored(ui_store, vid, 4, "left").mask, mask)
    assert not _stored(ui_store, vid, 5, "left").mask[300:310, 100:200].any()
    # the same mask again (Save pressed, a repeated event) writes nothing but is still answered
    again = handlers.on_paint(stroke_json(paint4.view, "left", mask, version=v4, seq=8), moved.view, "left",
                              moved.editor_state, req)
    assert 'data-seq="8"' in again.paint_ack and _stored(ui_store, vid, 4, "left").version == v4
    # a stroke on the frame on screen redraws the Review image but leaves the painter alone
    here = _stored(ui_store, vid, 5, "left").mask.copy()
    here[400:410, 300:340] = True
    on_page = handlers.on_paint(stroke_json(moved.view, "left", here, seq=9), moved.view, "left", moved.editor_state, req)
    assert "left mask · saved" in on_page.status and on_page.overview and on_page.editor is None


def test_paint_strokes_that_are_stale_damaged_or_of_the_wrong_size_change_nothing(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    vid = videos[B]
    screen = handlers.on_tab(handlers._open(req, vid, 6, "left", None).view, "left", EditorState(), True, req)
    before = _stored(ui_store, vid, 6, "left")
    stale = handlers.on_paint(stroke_json(screen.view, "left", before.mask, version=before.version - 1), screen.view,
                              "left", screen.editor_state, req)
    assert "Stroke not saved" in stale.status and 'data-saved="0"' in stale.paint_ack and 'data-error="conflict"' in \
        stale.paint_ack
    assert f'data-version="{before.version}"' in stale.editor  # the painter is given the stored label again
    small = np.zeros((240, 320), bool)
    assert "320x240 but the frame is 640x480" in handlers.on_paint(
        stroke_json(screen.view, "left", small), screen.view, "left", screen.editor_state, req).status
    for junk in ("", "not json", json.dumps({"tool": "left"})):
        assert "paint again" in handlers.on_paint(junk, screen.view, "left", screen.editor_state, req).status
    forged = json.loads(stroke_json(screen.view, "left", before.mask))
    forged["video_id"] = videos[D]  # a video that is not rita's
    out = handlers.on_paint(json.dumps(forged), screen.view, "left", screen.editor_state, req)
    assert "not assigned to you" in out.status
    after = _stored(ui_store, vid, 6, "left")
    assert after.version == before.version and after.rle == before.rle


def test_display_options_redraw_the_frame_and_stay_for_the_next_one(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    state = handlers._open(req, videos[B], 2, "left", None).view
    full = _read_png(handlers._open(req, videos[B], 2, "left", None).overview)
    outlined = handlers.on_display(state, "left", [], EditorState(), 60, True, req)
    assert outlined.editor_state.opacity == 0.6 and outlined.editor_state.contour is True
    lines = _read_png(outlined.overview)
    mask = _stored(ui_store, videos[B], 2, "left").mask
    inner = mask & np.roll(mask, 4, 0) & np.roll(mask, -4, 0) & np.roll(mask, 4, 1) & np.roll(mask, -4, 1)
    frame = ui_store.read(lambda s: frame_rgb(s, state.frame_id))
    # contours only: the inside of the mask shows the frame as it is (but for the tip marker and
    # JPEG noise); filled, it is tinted
    outlined_diff = np.median(np.abs(lines[inner].astype(int) - frame[inner].astype(int)))
    filled_diff = np.median(np.abs(full[inner].astype(int) - frame[inner].astype(int)))
    assert outlined_diff < 6 and filled_diff > 4 * outlined_diff, (outlined_diff, filled_diff)
    nxt = handlers.on_step(outlined.view, "left", outlined.editor_state, +1, req)
    assert nxt.view.frame_index == 3  # the options live in the page's editor state, for every frame


def test_undo_redo_and_propagate_through_handlers(ui_store, handlers, videos):
    req = _req(ui_store, "eve")
    vid = videos[B]
    state = handlers._open(req, vid, 15, "left", None).view
    acc = handlers.on_status(state, "left", None, "accepted", req)
    assert "left accepted · saved" in acc.status and acc.overview is None  # a light save: pixels stay
    assert handlers.on_queue(acc.view, req).queue is not None
    und = handlers.on_undo(acc.view, "left", None, req)
    assert "undo: left accept" in und.status
    red = handlers.on_redo(und.view, "left", None, req)
    assert "redo: left accept" in red.status
    prop = handlers.on_propagate(red.view, "left", None, 3, None, req)
    assert "propagated to 3 frames (dis-optical-flow" in prop.status
    assert _stored(ui_store, vid, 16, "left").flags["propagated_from"] == 15


def test_click_to_refine_uses_sam2_when_configured(ui_store, videos, tiny_sam2_dir):
    """The SAM 2 route end to end with a tiny random model: encoder once per frame, mask saved."""
    from labeltool.ui.handlers import UiConfig

    h = UiHandlers(ui_store, UiConfig(sam2=str(tiny_sam2_dir), device="cpu"))
    req = _req(ui_store, "rita")
    state = h._open(req, videos[B], 7, "left", None).view
    mask = _stored(ui_store, videos[B], 7, "left").mask
    ys, xs = np.nonzero(mask)
    points = [[float(xs[len(xs) // 2]), float(ys[len(ys) // 2]), 1], [5.0, 470.0, 0]]
    out = h.on_refine(state, "left", points, None, req)
    assert "mask refined (sam2)" in out.status, out.status
    assert h.segmenter()._key == state.frame_id  # the image embedding is cached for this frame
    stored = _stored(ui_store, videos[B], 7, "left")
    assert stored.status is LabelStatus.CORRECTED and stored.source == "human" and stored.version == 2


def test_difficult_and_occluded_toggle_from_the_page_and_show_in_the_header(ui_store, handlers, videos):
    req = _req(ui_store, "rita")
    vid = videos[B]
    state = handlers._open(req, vid, 12, "left", None).view
    hard = handlers.on_difficult(state, "left", None, req)
    assert "frame difficult · saved" in hard.status and 'id="lt-frame-difficult"' in hard.header
    assert hard.overview is None  # a light save: the pixels stay
    hidden = handlers.on_occluded(hard.view, "left", None, req)
    assert "left occluded · saved" in hidden.status and 'id="lt-occluded-left"' in hidden.header
    assert _stored(ui_store, vid, 12, "left").occluded and _stored(ui_store, vid, 12, "left").flags["difficult"]
    easy = handlers.on_difficult(hidden.view, "left", None, req)
    assert "frame not difficult" in easy.status and "lt-frame-difficult" not in easy.header


def test_cancel_stops_the_pages_running_propagation_and_keeps_what_it_computed(ui_store, handlers, videos):
    import threading

    req = _req(ui_store, "eve")
    state = handlers._open(req, videos[B], 0, "left", None).view
    assert "no propagation is running" in handlers.on_cancel_propagation(req).status
    answers: list = []
    run = threading.Thread(target=lambda: answers.append(handlers.on_propagate(state, "left", None, 29, 0, req)))
    run.start()
    said = ""
    while run.is_alive() and "cancelling" not in said:  # the page's Cancel, as soon as the run is registered
        said = handlers.on_cancel_propagation(req).status
    run.join(timeout=120)
    assert "cancelling the propagation" in said
    assert "cancelled" in answers[0].status and "stopped at frame" in answers[0].status, answers[0].status
    assert "no propagation is running" in handlers.on_cancel_propagation(req).status
