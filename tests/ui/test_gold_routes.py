"""A resident cannot reach a gold frame's reference label through any of the page's routes.

Every handler that reads or writes a frame, called with a resident's real ``gr.Request`` on a gold
frame whose lane-0 labels a lead made: what comes back is the machine's proposal in the resident's
own gold lane, the reference's history is out of reach, and the lead-only routes refuse.
"""

from __future__ import annotations

import pytest

from labeltool.curate import actions
from labeltool.curate.gold import mark_gold
from labeltool.curate.timeline import GOLD, decode
from labeltool.ui.handlers import UiHandlers
from tests.ui.requests import request_for

B = "Suturing_B001"
G = 7


@pytest.fixture
def gold_store(ui_store, users, videos):
    vid = videos[B]
    view = actions.load_view(ui_store, users["leo"], vid, G)
    actions.set_frame_status(ui_store, users["leo"], vid, G, view.versions, "accepted")
    mark_gold(ui_store, B, [G], added_by="leo")
    return ui_store


def _cells(screen) -> list:
    html = screen.timeline
    return decode(html.split('data-cells="', 1)[1].split('"', 1)[0])


def _machine(header: str) -> bool:
    return "test-fixture" in header and "v0" in header and "Accepted" not in header and "accepted" not in header


def test_every_frame_route_shows_a_resident_the_proposal_and_never_the_reference(gold_store, videos):
    import gradio as gr
    from starlette.requests import Request

    vid = videos[B]
    h = UiHandlers(gold_store)
    req = request_for(gold_store, "rita")
    opened = h.on_video(vid, "left", None, req)
    assert not any(c.marks & GOLD for c in _cells(opened))  # the timeline marks nothing for her
    assert _cells(opened)[G].left == "t"
    jumped = h.on_jump(opened.view, "left", None, G, req)
    assert jumped.view.frame_index == G and _machine(jumped.header), jumped.header
    assert all(v == 0 for v in jumped.view.versions.values())
    stepped = h.on_step(h.on_jump(opened.view, "left", None, G - 1, req).view, "left", None, +1, req)
    assert stepped.view.frame_index == G and _machine(stepped.header)
    undo = h.on_undo(jumped.view, "left", None, req)  # leo's accept is not in her history
    assert "nothing to undo" in undo.status, undo.status
    queue = h.on_queue(jumped.view, req)
    assert not any(c.marks & GOLD for c in _cells(queue)) and _cells(queue)[G].left == "t"
    prop = h.on_propagate(jumped.view, "left", None, 2, 0, req)
    assert "propagated to 2 frames" in prop.status
    marked = h.on_mark_gold(jumped.view, "left", None, req)
    assert "only a lead" in marked.status

    # the dashboard's link form opens the frame the same way
    token = req.request.headers["cookie"].split("=", 1)[1]
    scope = {"type": "http", "method": "GET", "path": "/", "query_string": f"video={vid}&frame={G}".encode(),
             "headers": [(b"cookie", f"labeltool_session={token}".encode())]}
    linked = h.on_load("left", None, gr.Request(request=Request(scope)))
    assert linked.view.frame_index == G and _machine(linked.header)

    # a lead sees the reference and the mark
    lead = request_for(gold_store, "leo")
    lead_view = h.on_jump(h.on_video(vid, "left", None, lead).view, "left", None, G, lead)
    assert not _machine(lead_view.header) and all(v > 0 for v in lead_view.view.versions.values())
    assert _cells(h.on_queue(lead_view.view, lead))[G].marks & GOLD


def test_the_gold_scores_and_the_dashboard_refuse_a_resident(gold_store):
    import gradio as gr

    from labeltool.ui.dashboard import dashboard_outputs
    from labeltool.ui.gold_view import gold_outputs

    for name in ("rita", "remy", "eve"):
        req = request_for(gold_store, name)
        with pytest.raises(gr.Error):
            gold_outputs(gold_store, req)
        with pytest.raises(gr.Error):
            dashboard_outputs(gold_store, req)
    html, chart = gold_outputs(gold_store, request_for(gold_store, "leo"))
    assert "1 gold frame(s)" in html and chart.ndim == 3 and chart.shape[2] == 3
