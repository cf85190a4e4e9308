"""Undo and redo replayed from the revision table: own changes only, grouped steps, version checks."""

from __future__ import annotations

import pytest

from labeltool.curate import actions, history
from labeltool.curate.actions import ActionError
from labeltool.record import LabelStatus
from labeltool.store.labels import EditConflict
from tests.curate.builders import stored_label

B = "Suturing_B001"


def _stored(store, vid, index, tool, lane=0):
    return stored_label(store, vid, index, tool, lane)


def _versions(store, user, vid, index):
    return actions.load_view(store, user, vid, index).versions


def test_undo_redo_walks_back_and_forth_through_edits(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    proposal = _stored(ui_store, vid, 3, "left")
    v = _versions(ui_store, rita, vid, 3)
    actions.set_tip(ui_store, rita, vid, 3, "left", v["left"], (10.0, 10.0))
    v = _versions(ui_store, rita, vid, 3)
    actions.set_status(ui_store, rita, vid, 3, "left", v["left"], "accepted")

    r = history.undo(ui_store, rita, vid, 3, _versions(ui_store, rita, vid, 3))
    assert "accept" in r.message
    cur = _stored(ui_store, vid, 3, "left")
    assert cur.status is LabelStatus.CORRECTED and cur.tip_xy == (10.0, 10.0)
    history.undo(ui_store, rita, vid, 3, _versions(ui_store, rita, vid, 3))
    cur = _stored(ui_store, vid, 3, "left")
    assert cur.status is LabelStatus.PROPOSED and cur.tip_xy == proposal.tip_xy and cur.rle == proposal.rle
    with pytest.raises(ActionError, match="nothing to undo"):
        history.undo(ui_store, rita, vid, 3, _versions(ui_store, rita, vid, 3))

    history.redo(ui_store, rita, vid, 3, _versions(ui_store, rita, vid, 3))
    assert _stored(ui_store, vid, 3, "left").tip_xy == (10.0, 10.0)
    history.redo(ui_store, rita, vid, 3, _versions(ui_store, rita, vid, 3))
    assert _stored(ui_store, vid, 3, "left").status is LabelStatus.ACCEPTED
    with pytest.raises(ActionError, match="nothing to redo"):
        history.redo(ui_store, rita, vid, 3, _versions(ui_store, rita, vid, 3))


def test_a_new_edit_clears_redo_and_undo_survives_a_fresh_store(ui_store, users, videos):
    from labeltool.store import Store

    rita, vid = users["rita"], videos[B]
    actions.set_tip(ui_store, rita, vid, 4, "right", _versions(ui_store, rita, vid, 4)["right"], (20.0, 30.0))
    history.undo(ui_store, rita, vid, 4, _versions(ui_store, rita, vid, 4))
    actions.set_tip(ui_store, rita, vid, 4, "right", _versions(ui_store, rita, vid, 4)["right"], (40.0, 50.0))
    with pytest.raises(ActionError, match="nothing to redo"):
        history.redo(ui_store, rita, vid, 4, _versions(ui_store, rita, vid, 4))
    reopened = Store.open(ui_store.url)  # like a server restart
    try:
        history.undo(reopened, rita, vid, 4, _versions(reopened, rita, vid, 4))
        assert _stored(reopened, vid, 4, "right").tip_xy != (40.0, 50.0)
    finally:
        reopened.close()


def test_a_swap_is_undone_as_one_step(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    idx = next(i for i in range(30) if all(_stored(ui_store, vid, i, t) is not None for t in ("left", "right")))
    before = {t: _stored(ui_store, vid, idx, t) for t in ("left", "right")}
    actions.swap_tools(ui_store, rita, vid, idx, _versions(ui_store, rita, vid, idx))
    assert _stored(ui_store, vid, idx, "left").rle == before["right"].rle
    r = history.undo(ui_store, rita, vid, idx, _versions(ui_store, rita, vid, idx))
    assert "left swap and right swap" in r.message or "right swap and left swap" in r.message
    for t in ("left", "right"):
        assert _stored(ui_store, vid, idx, t).rle == before[t].rle


def test_undo_only_reverts_your_own_change_and_checks_versions(ui_store, users, videos):
    rita, eve, vid = users["rita"], users["eve"], videos[B]
    actions.set_tip(ui_store, eve, vid, 6, "left", _versions(ui_store, eve, vid, 6)["left"], (11.0, 12.0))
    with pytest.raises(ActionError, match="made by eve"):
        history.undo(ui_store, rita, vid, 6, _versions(ui_store, rita, vid, 6))
    stale = _versions(ui_store, eve, vid, 6)
    actions.set_tip(ui_store, eve, vid, 6, "left", stale["left"], (13.0, 14.0))
    with pytest.raises(EditConflict):
        history.undo(ui_store, eve, vid, 6, stale)
    assert _stored(ui_store, vid, 6, "left").tip_xy == (13.0, 14.0)
