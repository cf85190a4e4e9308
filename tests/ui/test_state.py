"""The typed page state and its Gradio boundary: round trips, hostile values, the editor's bookkeeping,
and the render builders (what each kind of answer changes on the page)."""

from __future__ import annotations

import pytest

from labeltool.curate.frames import load_view
from labeltool.ui.screen import Paint, frame_screen, light_screen, open_screen, status_screen
from labeltool.ui.state import DEFAULT_OPACITY, EditorState, PageState, PendingEdit, points_from_value

B = "Suturing_B001"
PAGE = PageState(video_id=3, frame_index=4, frame_id=104, frame_count=30, versions={"left": 2, "right": 1},
                 lane=1, video_name=B, timestamp_s=0.27, source_index=8)
PENDING = PendingEdit(video_id=3, frame_index=4, tool="left", version=2, tip_xy=(10.0, 20.0), what="Your left tip")


def test_page_and_editor_state_survive_the_round_trip_through_plain_values():
    assert PageState.from_value(PAGE.to_value()) == PAGE
    editor = EditorState(active=True, pending=PENDING, opacity=0.7, contour=True)
    assert EditorState.from_value(editor.to_value()) == editor
    assert EditorState.from_value(EditorState().to_value()) == EditorState()
    assert PageState.from_value(PAGE) is PAGE and EditorState.from_value(editor) is editor  # already typed


@pytest.mark.parametrize(
    "value, expected",
    [
        (None, None),                                     # no frame open yet
        ({}, None),                                       # nothing useful
        ({"video_id": "x"}, None),                        # not a video id
        ("a string", None),                               # not a state at all
        ({"video_id": 5, "versions": "junk"},             # missing fields get defaults, junk versions none
         PageState(video_id=5, frame_index=0, frame_id=0, frame_count=0, versions={})),
    ],
)
def test_page_state_from_hostile_values(value, expected):
    assert PageState.from_value(value) == expected


@pytest.mark.parametrize(
    "value, expected",
    [
        (None, EditorState()),
        ({"active": 1, "entries": [{"sig": "a"}, "junk"]}, EditorState(active=True)),  # keys of old builds ignored
        ({"opacity": "x", "contour": 0}, EditorState()),                               # unreadable opacity: default
        ({"opacity": 7, "contour": "yes"}, EditorState(opacity=1.0, contour=True)),    # clipped to [0, 1]
        ({"pending": {"kind": "tip", "tool": "left"}}, EditorState()),                 # a pending tip needs a place
        ({"pending": PENDING.to_value()}, EditorState(pending=PENDING)),
    ],
)
def test_editor_state_from_hostile_values(value, expected):
    assert EditorState.from_value(value) == expected


def test_display_options_and_the_pending_edit_are_kept_on_the_editor_state():
    editor = EditorState().with_display(0.1, True)
    assert (editor.opacity, editor.contour) == (0.1, True) and EditorState().opacity == DEFAULT_OPACITY
    assert editor.with_display(float("nan"), False).opacity == 0.1  # NaN: unchanged
    assert editor.with_pending(PENDING).pending.target == ("tip", 3, 4, "left")
    assert editor.with_active(True).with_pending(PENDING).with_pending(None) == editor.with_active(True)


def test_points_from_value_keeps_only_well_formed_clicks():
    assert points_from_value([[1, 2, 1], [3.5, 4, 0], [1, 2], "x"]) == [[1.0, 2.0, 1], [3.5, 4.0, 0]]
    assert points_from_value(None) == []


def test_each_builder_changes_only_its_parts_of_the_page(ui_store, users, videos):
    view = load_view(ui_store, users["rita"], videos[B], 4)
    closed, opened = EditorState(), EditorState(active=True)
    assert status_screen("hi").status and status_screen("hi").view is None
    light = light_screen(PageState.of(view), view.labels, message="saved")
    assert light.header and light.view == PageState.of(view) and light.overview is None and light.editor is None
    follow_closed = frame_screen(view, "left", closed)
    assert follow_closed.overview and follow_closed.points == [] and follow_closed.editor is None
    follow_open = frame_screen(view, "left", opened)
    assert f'data-frame="4" data-frame-id="{view.frame_id}" data-tool="left"' in follow_open.editor
    assert frame_screen(view, "left", opened, paint=Paint.KEEP).editor is None  # a stroke stays in the editor
    redraw = frame_screen(view, "left", closed, paint=Paint.REDRAW)
    assert f'data-version="{view.labels["left"].version}"' in redraw.editor
    assert "/gradio_api/file=" in redraw.editor and 'data-w="640"' in redraw.editor
    full = open_screen(view, "left", closed, [])
    assert full.queue and full.progress and full.meta and full.overview and "lt-tl-data" in full.timeline
    assert full.as_tuple(["view"])[0] == PageState.of(view).to_value()  # plain values for Gradio
