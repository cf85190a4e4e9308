"""EventOrder and Screen.status_only: a late answer never redraws an older frame."""

from __future__ import annotations

import threading

from labeltool.ui.screen import EventOrder, Screen
from labeltool.ui.state import EditorState, PageState


def test_an_event_begun_before_a_navigation_is_superseded():
    order = EventOrder()
    refine = order.begin("tab-1", navigates=False)
    other_tab = order.begin("tab-2", navigates=False)
    jump = order.begin("tab-1", navigates=True)
    assert order.superseded("tab-1", refine)       # its answer must not redraw frame 6
    assert not order.superseded("tab-1", jump)     # the navigation itself draws
    assert not order.superseded("tab-2", other_tab)  # another page is not affected
    later = order.begin("tab-1", navigates=False)  # an edit on the new frame
    assert not order.superseded("tab-1", later)


def test_an_older_navigation_is_superseded_by_a_newer_one():
    order = EventOrder()
    first = order.begin("tab", navigates=True)
    second = order.begin("tab", navigates=True)
    assert order.superseded("tab", first) and not order.superseded("tab", second)


def test_no_session_is_never_superseded_and_old_sessions_are_forgotten():
    order = EventOrder(max_sessions=2)
    t = order.begin(None, navigates=True)
    assert not order.superseded(None, t)
    a = order.begin("a", navigates=False)
    order.begin("a", navigates=True)
    order.begin("b", navigates=True)
    order.begin("c", navigates=True)  # "a" is the oldest of three: forgotten
    assert not order.superseded("a", a)


def test_tickets_are_unique_under_concurrency():
    order, out = EventOrder(), []
    lock = threading.Lock()

    def take():
        for _ in range(500):
            t = order.begin("tab", navigates=True)
            with lock:
                out.append(t)

    threads = [threading.Thread(target=take) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(set(out)) == len(out) == 2000
    assert not order.superseded("tab", max(out)) and order.superseded("tab", min(out))


def test_status_only_keeps_the_message_and_the_strokes_answer_and_nothing_that_redraws():
    page = PageState(video_id=1, frame_index=6, frame_id=7, frame_count=30, versions={"left": 1, "right": 1})
    full = Screen(overview="f.jpeg", header="<h>", status="<p>saved</p>", view=page, points=[],
                  queue="<table>", progress="<bar>", timeline="<tl>", meta="<m>", editor="<src>",
                  editor_state=EditorState(), paint_ack="<ack>", videos=[1], user="rita", dashboard="<d>")
    slim = full.status_only()
    assert slim.status == "<p>saved</p>" and slim.paint_ack == "<ack>"  # the painter learns its version
    assert all(getattr(slim, n) is None for n in Screen.names() if n not in ("status", "paint_ack"))
