"""Propagation runs: marked proposals on the next frames, human edits kept, bad requests refused."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.curate import actions
from labeltool.curate.actions import ActionError
from labeltool.curate.propagation import propagate
from labeltool.record import LabelStatus
from tests.curate.builders import stored_label

B = "Suturing_B001"


def _stored(store, vid, index, tool, lane=0):
    return stored_label(store, vid, index, tool, lane)


def _versions(store, user, vid, index):
    return actions.load_view(store, user, vid, index).versions


def test_propagate_stores_marked_proposals_and_keeps_human_edits(ui_store, users, videos, synth_dir):
    from labeltool.masks import mask_iou
    from labeltool.synth import load_ground_truth

    eve, vid = users["eve"], videos[B]
    gt = load_ground_truth(synth_dir, B)
    view = actions.load_view(ui_store, eve, vid, 10)
    good = gt.mask(view.source_index, 0)
    actions.save_mask(ui_store, eve, vid, 10, "left", view.versions["left"], good)
    human = actions.load_view(ui_store, eve, vid, 12)
    actions.set_status(ui_store, eve, vid, 12, "left", human.versions["left"], "accepted")
    kept_rle = _stored(ui_store, vid, 12, "left").rle

    res = propagate(ui_store, eve, vid, 10, "left", 4)
    assert res.outcomes[12] == "kept-human" and _stored(ui_store, vid, 12, "left").rle == kept_rle
    assert {res.outcomes[i] for i in (11, 13, 14)} == {"replaced"}
    for i in (11, 13, 14):
        rec = _stored(ui_store, vid, i, "left")
        assert rec.status is LabelStatus.PROPOSED and rec.source == "propagate" and rec.run_id == res.run_id
        assert rec.flags["propagated"] is True and rec.flags["propagated_from"] == 10
        fixture_iou = mask_iou(actions.load_view(ui_store, eve, vid, i).labels["left"].mask, gt.mask(i * 2, 0))
        # 0.8, or where the tool moved so far that keeping frame 10's mask scores under 0.7,
        # clearly better than keeping it (the tool in this clip speeds up towards frame 14).
        unmoved = mask_iou(good, gt.mask(i * 2, 0))
        assert fixture_iou > min(0.8, unmoved + 0.1), f"frame {i}: propagated IoU {fixture_iou:.2f}, unmoved {unmoved:.2f}"
    assert "kept your edits on frame 12" in res.message


def test_propagate_refuses_bad_requests(ui_store, users, videos):
    eve, vid = users["eve"], videos[B]
    with pytest.raises(ActionError, match="1..60 frames"):
        propagate(ui_store, eve, vid, 3, "left", 0)
    with pytest.raises(ActionError, match="last frame"):
        propagate(ui_store, eve, vid, 29, "left", 3)
    view = actions.load_view(ui_store, eve, vid, 3)
    actions.mark_absent(ui_store, eve, vid, 3, "left", view.versions["left"])
    with pytest.raises(ActionError, match="no mask on frame 3"):
        propagate(ui_store, eve, vid, 3, "left", 3)
    assert np.all([_stored(ui_store, vid, i, "left").source == "test-fixture" for i in (4, 5, 6)])
