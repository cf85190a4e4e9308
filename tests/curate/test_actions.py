"""Every edit action as a plain function over a real store (no browser, no Gradio)."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.curate import actions
from labeltool.curate.actions import ActionError
from labeltool.curate.users import AccessDenied
from labeltool.record import LabelStatus
from labeltool.store.labels import EditConflict, get_label, revisions_for
from labeltool.store.videos import get_frame
from tests.curate.builders import stored_label

B, C, D = "Suturing_B001", "Suturing_C001", "Suturing_D001"


def _stored(store, video_id, index, tool, lane=0):
    return stored_label(store, video_id, index, tool, lane)


def test_load_view_shows_frame_labels_and_metadata(ui_store, users, videos):
    view = actions.load_view(ui_store, users["rita"], videos[B], 3)
    assert view.rgb.shape == (480, 640, 3) and view.rgb.dtype == np.uint8
    assert view.frame_index == 3 and view.frame_count == 30
    assert view.timestamp_s == pytest.approx(3 / 15, abs=1e-6)
    assert view.meta["surgeon"] == "B" and view.meta["skill"] == "N"
    left = view.labels["left"]
    assert left.status is LabelStatus.PROPOSED and left.source == "test-fixture" and left.version == 1
    assert left.area > 0


def test_save_mask_writes_once_and_repeating_it_writes_nothing(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    view = actions.load_view(ui_store, rita, vid, 4)
    mask = view.labels["left"].mask.copy()
    mask[:, :20] = False
    mask[200:220, 300:330] = True
    res = actions.save_mask(ui_store, rita, vid, 4, "left", view.versions["left"], mask)
    assert res.changed and res.records["left"].version == 2
    stored = _stored(ui_store, vid, 4, "left")
    assert np.array_equal(stored.mask, mask)
    assert stored.status is LabelStatus.CORRECTED and stored.source == "human" and stored.author == "rita"
    assert stored.flags["proposal_source"] == "test-fixture"
    again = actions.save_mask(ui_store, rita, vid, 4, "left", 2, mask)
    assert not again.changed and _stored(ui_store, vid, 4, "left").version == 2


def test_second_save_of_the_same_version_is_refused_with_the_current_label(ui_store, users, videos):
    vid = videos[B]
    eve, rita = users["eve"], users["rita"]
    v_rita = actions.load_view(ui_store, rita, vid, 5)
    v_eve = actions.load_view(ui_store, eve, vid, 5)
    actions.set_tip(ui_store, eve, vid, 5, "right", v_eve.versions["right"], (100.0, 100.0))
    with pytest.raises(EditConflict) as err:
        actions.set_tip(ui_store, rita, vid, 5, "right", v_rita.versions["right"], (200.0, 200.0))
    assert "changed by eve" in str(err.value) and "reload" in str(err.value)
    assert err.value.current.tip_xy == (100.0, 100.0)
    assert _stored(ui_store, vid, 5, "right").tip_xy == (100.0, 100.0)


def test_tip_outside_mask_is_flagged_and_warned(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    view = actions.load_view(ui_store, rita, vid, 6)
    ys, xs = np.nonzero(~view.labels["left"].mask)
    res = actions.set_tip(ui_store, rita, vid, 6, "left", view.versions["left"], (float(xs[0]), float(ys[0])))
    assert res.warnings and "outside its mask" in res.warnings[0]
    assert _stored(ui_store, vid, 6, "left").flags["tip_outside_mask"] is True
    ys, xs = np.nonzero(view.labels["left"].mask)
    res = actions.set_tip(ui_store, rita, vid, 6, "left", res.records["left"].version, (float(xs[0]), float(ys[0])))
    assert not res.warnings and "tip_outside_mask" not in _stored(ui_store, vid, 6, "left").flags


@pytest.mark.parametrize(
    "call, fragment",
    [
        # a click outside the frame
        (lambda s, u, v, ver: actions.set_tip(s, u, v, 7, "left", ver, (640.0, 10.0)), "outside the 640x480 frame"),
        # an uploaded mask of the wrong size
        (lambda s, u, v, ver: actions.save_mask(s, u, v, 7, "left", ver, np.ones((240, 320), bool)), "reload the frame"),
        # an unknown tool name
        (lambda s, u, v, ver: actions.set_tip(s, u, v, 7, "middle", ver, (1.0, 1.0)), "choose left or right"),
        # a frame that does not exist
        (lambda s, u, v, ver: actions.set_tip(s, u, v, 99, "left", ver, (1.0, 1.0)), "frames 0..29"),
    ],
)
def test_bad_input_gets_a_clear_message_and_changes_nothing(ui_store, users, videos, call, fragment):
    from labeltool.store import StoreError

    rita, vid = users["rita"], videos[B]
    before = _stored(ui_store, vid, 7, "left")
    with pytest.raises(StoreError) as err:
        call(ui_store, rita, vid, before.version)
    assert fragment in str(err.value)
    after = _stored(ui_store, vid, 7, "left")
    assert after.version == before.version and after.rle == before.rle and after.tip_xy == before.tip_xy


def test_accept_reject_absent_per_tool_and_per_frame(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    view = actions.load_view(ui_store, rita, vid, 8)
    r = actions.set_status(ui_store, rita, vid, 8, "left", view.versions["left"], "accepted")
    assert r.records["left"].status is LabelStatus.ACCEPTED and r.records["left"].source == "test-fixture"
    r = actions.mark_absent(ui_store, rita, vid, 8, "right", view.versions["right"])
    right = _stored(ui_store, vid, 8, "right")
    assert right.status is LabelStatus.ABSENT and right.is_empty and right.tip_xy is None and not right.visible
    with pytest.raises(ActionError, match="accepted or rejected"):
        actions.set_status(ui_store, rita, vid, 8, "right", right.version, "proposed")
    kept = actions.set_status(ui_store, rita, vid, 8, "right", right.version, "accepted")
    assert not kept.changed and kept.records["right"].status is LabelStatus.ABSENT  # absent stays absent


def test_accepting_a_frame_with_no_proposal_for_a_tool_records_it_absent(ui_store, users, videos):
    eve = users["eve"]
    vid = videos[B]
    idx = 9  # the fixture's proposer lost the right tool here
    view = actions.load_view(ui_store, eve, vid, idx)
    assert view.labels["right"].version == 0 and view.labels["left"].area > 0
    r = actions.set_frame_status(ui_store, eve, vid, idx, view.versions, "accepted")
    assert {t: rec.status for t, rec in r.records.items()} == {"left": LabelStatus.ACCEPTED, "right": LabelStatus.ABSENT}
    versions = {t: x.version for t, x in r.records.items()}
    r = actions.set_frame_status(ui_store, eve, vid, idx, versions, "rejected")
    assert r.records["left"].status is LabelStatus.REJECTED and r.records["right"].status is LabelStatus.ABSENT


def test_a_frame_accept_with_one_stale_version_writes_nothing(ui_store, users, videos):
    rita, eve, vid = users["rita"], users["eve"], videos[B]
    view = actions.load_view(ui_store, rita, vid, 10)
    actions.set_tip(ui_store, eve, vid, 10, "right", view.versions["right"], (300.0, 40.0))
    with pytest.raises(EditConflict):
        actions.set_frame_status(ui_store, rita, vid, 10, view.versions, "accepted")
    assert _stored(ui_store, vid, 10, "left").status is LabelStatus.PROPOSED  # nothing half-written
    assert _stored(ui_store, vid, 10, "left").version == view.versions["left"]


def test_swap_exchanges_masks_and_tips_in_one_transaction(ui_store, users, videos):
    rita, vid = users["rita"], videos[B]
    view = actions.load_view(ui_store, rita, vid, 11)
    left, right = view.labels["left"], view.labels["right"]
    r = actions.swap_tools(ui_store, rita, vid, 11, view.versions)
    assert np.array_equal(r.records["left"].mask, right.mask) and np.array_equal(r.records["right"].mask, left.mask)
    assert r.records["left"].tip_xy == right.tip_xy and r.records["right"].tip_xy == left.tip_xy
    stale = dict(view.versions)
    with pytest.raises(EditConflict):
        actions.swap_tools(ui_store, rita, vid, 11, stale)


def test_residents_only_reach_their_assigned_videos(ui_store, users, videos):
    rita = users["rita"]
    with pytest.raises(AccessDenied, match="not assigned to you"):
        actions.load_view(ui_store, rita, videos[D], 0)
    with pytest.raises(AccessDenied):
        actions.set_tip(ui_store, rita, videos[D], 0, "left", 1, (5.0, 5.0))
    assert actions.load_view(ui_store, users["eve"], videos[D], 0).frame_index == 0
    assert actions.load_view(ui_store, users["leo"], videos[D], 0).frame_index == 0


def test_second_annotator_lane_starts_from_the_proposal_not_the_correction(ui_store, users, videos):
    vid = videos[B]
    rita, remy = users["rita"], users["remy"]
    view = actions.load_view(ui_store, rita, vid, 12)
    actions.mark_absent(ui_store, rita, vid, 12, "left", view.versions["left"])
    lane1 = actions.load_view(ui_store, remy, vid, 12)
    assert lane1.lane == 1 and lane1.labels["left"].version == 0
    assert lane1.labels["left"].source == "test-fixture" and lane1.labels["left"].area > 0
    r = actions.set_status(ui_store, remy, vid, 12, "left", 0, "accepted")
    assert r.records["left"].version == 1
    assert _stored(ui_store, vid, 12, "left", lane=1).status is LabelStatus.ACCEPTED
    assert _stored(ui_store, vid, 12, "left", lane=0).status is LabelStatus.ABSENT


def test_refine_with_points_moves_the_mask_towards_the_tool(ui_store, users, videos, synth_dir):
    from labeltool.masks import mask_iou
    from labeltool.synth import load_ground_truth

    rita, vid = users["rita"], videos[B]
    view = actions.load_view(ui_store, rita, vid, 2)
    gt = load_ground_truth(synth_dir, B).mask(view.source_index, 0)
    cur = view.labels["left"].mask
    fn_y, fn_x = np.nonzero(gt & ~cur)
    fp_y, fp_x = np.nonzero(cur & ~gt)
    points = [(float(fn_x[len(fn_x) // 2]), float(fn_y[len(fn_y) // 2]), 1),
              (float(fp_x[len(fp_x) // 2]), float(fp_y[len(fp_y) // 2]), 0)]
    r = actions.refine_with_points(ui_store, rita, vid, 2, "left", view.versions["left"], points)
    assert r.changed and "grabcut" in r.message
    assert mask_iou(r.records["left"].mask, gt) > mask_iou(cur, gt) + 0.1
    assert revisions_for_label(ui_store, vid, 2, "left")[-1].action == "refine"
    with pytest.raises(ActionError, match="outside the 640x480 frame"):
        actions.refine_with_points(ui_store, rita, vid, 2, "left", r.records["left"].version, [(700.0, 5.0, 1)])


def revisions_for_label(store, vid, index, tool):
    def _q(s):
        row = get_label(s, get_frame(s, vid, index).id, tool)
        return revisions_for(s, row.label_id)

    return store.read(_q)



def test_repeating_a_proposal_with_its_tip_outside_the_mask_writes_nothing(ui_store, users, videos):
    """The editor echoes the stored layer back: that must not become a human edit (nor count in
    the effort figures), even when finalising the proposal would flag its tip."""

    from labeltool.record import LabelRecord
    from labeltool.store.labels import apply_proposal
    from labeltool.store.models import Run

    rita, vid = users["rita"], videos[B]
    mask = np.zeros((480, 640), bool)
    mask[100:150, 100:200] = True
    rec = LabelRecord.from_mask(mask, tool="left", tip_xy=(400.0, 400.0), source="test-fixture")

    def _tx(s):
        run = Run(proposer="tip-outside", code_version="test", status="finished")
        s.add(run)
        s.flush()
        assert apply_proposal(s, rec, frame_id=get_frame(s, vid, 8).id, run_id=run.id) == "replaced"

    ui_store.write(_tx)
    view = actions.load_view(ui_store, rita, vid, 8)
    assert "tip_outside_mask" not in view.labels["left"].flags
    n = len(revisions_for_label(ui_store, vid, 8, "left"))
    res = actions.save_mask(ui_store, rita, vid, 8, "left", view.versions["left"], mask.copy())
    assert not res.changed and len(revisions_for_label(ui_store, vid, 8, "left")) == n
    assert _stored(ui_store, vid, 8, "left").status is LabelStatus.PROPOSED
