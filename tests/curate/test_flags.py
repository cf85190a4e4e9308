"""The difficult (frame) and occluded (tool) flags: saved with history, undone, kept by later edits."""

from __future__ import annotations

import pytest

from labeltool.curate import actions, history
from labeltool.curate.actions import ActionError
from labeltool.curate.flags import set_difficult, set_occluded
from labeltool.record import DIFFICULT, OCCLUDED, LabelRecord, LabelStatus
from labeltool.store.labels import apply_proposal, get_label_row, revisions_for
from labeltool.store.runs import add_run
from labeltool.store.videos import get_frame
from tests.curate.builders import stored_label

B = "Suturing_B001"


def _versions(store, user, vid, index):
    return actions.load_view(store, user, vid, index).versions


def test_difficult_flags_both_tools_in_one_undo_step_and_survives_a_new_proposal(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    before = {t: stored_label(ui_store, vid, 6, t) for t in ("left", "right")}
    res = set_difficult(ui_store, rita, vid, 6, _versions(ui_store, rita, vid, 6))
    assert res.changed and res.message.startswith("frame difficult")
    for tool in ("left", "right"):
        rec = stored_label(ui_store, vid, 6, tool)
        # a flag of the frame, not a correction: status, source and mask stay
        assert rec.flags[DIFFICULT] is True and rec.status is before[tool].status and rec.source == before[tool].source
        assert rec.rle == before[tool].rle and rec.version == before[tool].version + 1
    rows = ui_store.read(lambda s: [revisions_for(s, get_label_row(s, get_frame(s, vid, 6).id, t).id)[-1]
                                    for t in ("left", "right")])
    assert [r.action for r in rows] == ["difficult", "difficult"] and all(r.user_id == rita.id for r in rows)

    # a new machine proposal replaces the still-proposed labels but keeps the person's flag
    frame_id = ui_store.read(lambda s: get_frame(s, vid, 6).id)

    def propose(session):
        run = add_run(session, proposer="again", code_version="test")
        rec = LabelRecord.from_mask(before["left"].mask, tool="left", source="again", score=0.5)
        return apply_proposal(session, rec, frame_id=frame_id, run_id=run.id)

    assert ui_store.write(propose) == "replaced"
    assert stored_label(ui_store, vid, 6, "left").flags[DIFFICULT] is True
    assert stored_label(ui_store, vid, 6, "left").source == "again"

    # toggling again clears it; undo restores both tools together
    off = set_difficult(ui_store, rita, vid, 6, _versions(ui_store, rita, vid, 6))
    assert off.message.startswith("frame not difficult")
    assert not any(DIFFICULT in stored_label(ui_store, vid, 6, t).flags for t in ("left", "right"))
    undone = history.undo(ui_store, rita, vid, 6, _versions(ui_store, rita, vid, 6))
    assert "right not-difficult and left not-difficult" in undone.message  # one step, both tools
    assert all(stored_label(ui_store, vid, 6, t).flags[DIFFICULT] for t in ("left", "right"))


def test_occluded_is_a_correction_with_a_hidden_tip_kept_by_later_edits(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    cur = stored_label(ui_store, vid, 7, "left")
    res = set_occluded(ui_store, rita, vid, 7, "left", cur.version)
    rec = stored_label(ui_store, vid, 7, "left")
    assert res.message.startswith("left occluded · saved")
    assert rec.occluded and rec.flags[OCCLUDED] is True and rec.visible is False
    assert rec.status is LabelStatus.CORRECTED and rec.source == "human" and rec.rle == cur.rle

    # painting or moving the tip keeps it hidden; the flag travels with the mask in a swap
    mask = rec.mask.copy()
    mask[300:310, 300:320] = True
    actions.save_mask(ui_store, rita, vid, 7, "left", rec.version, mask)
    actions.set_tip(ui_store, rita, vid, 7, "left", stored_label(ui_store, vid, 7, "left").version, (305.0, 305.0))
    rec = stored_label(ui_store, vid, 7, "left")
    assert rec.occluded and rec.visible is False and rec.tip_xy == (305.0, 305.0)
    actions.swap_tools(ui_store, rita, vid, 7, _versions(ui_store, rita, vid, 7))
    assert stored_label(ui_store, vid, 7, "right").occluded and not stored_label(ui_store, vid, 7, "left").occluded
    assert stored_label(ui_store, vid, 7, "left").visible is True

    # absent drops the flag (the tool is not in the scene); occluded again brings it back as corrected
    right = stored_label(ui_store, vid, 7, "right")
    actions.mark_absent(ui_store, rita, vid, 7, "right", right.version)
    absent = stored_label(ui_store, vid, 7, "right")
    assert absent.status is LabelStatus.ABSENT and not absent.occluded
    set_occluded(ui_store, rita, vid, 7, "right", absent.version, True)
    hidden = stored_label(ui_store, vid, 7, "right")
    assert hidden.occluded and hidden.status is LabelStatus.CORRECTED and hidden.is_empty
    # accepting an occluded tool with an empty mask keeps it occluded: it is there, not absent
    actions.set_status(ui_store, rita, vid, 7, "right", hidden.version, "accepted")
    accepted = stored_label(ui_store, vid, 7, "right")
    assert accepted.status is LabelStatus.ACCEPTED and accepted.occluded and accepted.visible is False
    # and undo walks back through it
    history.undo(ui_store, rita, vid, 7, _versions(ui_store, rita, vid, 7))
    assert stored_label(ui_store, vid, 7, "right").status is LabelStatus.CORRECTED


def test_toggling_occluded_off_shows_the_tool_and_bad_records_name_the_fix(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    cur = stored_label(ui_store, vid, 8, "right")
    set_occluded(ui_store, rita, vid, 8, "right", cur.version)
    off = set_occluded(ui_store, rita, vid, 8, "right", cur.version + 1)
    rec = stored_label(ui_store, vid, 8, "right")
    assert off.message.startswith("right not occluded") and not rec.occluded and rec.visible is True
    again = set_occluded(ui_store, rita, vid, 8, "right", rec.version, False)
    assert not again.changed
    with pytest.raises(ActionError, match="unknown tool"):
        set_occluded(ui_store, rita, vid, 8, "middle", rec.version)
    with pytest.raises(ValueError, match="pass visible=False"):
        rec.with_changes(flags={OCCLUDED: True})
    with pytest.raises(ValueError, match="cannot be occluded"):
        rec.with_changes(flags={OCCLUDED: True}, visible=False, status=LabelStatus.ABSENT)
