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


def test_each_propagated_frame_has_a_confidence_and_a_high_threshold_stops_early(ui_store, users, videos):
    from labeltool.curate.queue import frame_items
    from labeltool.curate.users import lane_for
    from labeltool.refine.propagate import LOW_CONFIDENCE

    eve, vid = users["eve"], videos[B]
    res = propagate(ui_store, eve, vid, 20, "left", 4, min_confidence=None)
    assert sorted(res.confidences) == [21, 22, 23, 24] and res.stop is None
    assert all(0.0 <= c <= 1.0 for c in res.confidences.values())
    conf = [res.confidences[i] for i in (21, 22, 23, 24)]
    assert conf == sorted(conf, reverse=True)  # a frame is no surer than its weakest step since the seed
    for i in (21, 24):
        assert _stored(ui_store, vid, i, "left").flags["propagation_confidence"] == pytest.approx(res.confidences[i])
    assert "lowest confidence" in res.message

    threshold = (conf[0] + conf[-1]) / 2 if conf[0] > conf[-1] else conf[0] + 1e-3
    before = _stored(ui_store, vid, 4, "left").rle
    stopped = propagate(ui_store, eve, vid, 3, "left", 4, min_confidence=min(1.0, threshold))
    assert stopped.stop == LOW_CONFIDENCE and stopped.stopped_at is not None
    assert all(i < stopped.stopped_at for i in stopped.outcomes)  # nothing kept from the stop on
    assert f"stopped at frame {stopped.stopped_at}: confidence" in stopped.message
    if stopped.stopped_at == 4:
        assert _stored(ui_store, vid, 4, "left").rle == before

    items = ui_store.read(lambda session: {it.index: it for it in frame_items(session, vid, lane_for(session, eve, vid))})
    assert items[24].propagated and items[21].propagated  # marked on the timeline
    # how a low confidence raises a frame in the queue: tests/sample/test_strata.py (one formula)


def test_with_sam2_the_run_is_mask_prompted_records_its_method_and_stops_rather_than_swap(ui_store, users, videos,
                                                                                          tmp_path):
    """The SAM 2 route end to end with a tiny random SAM 2 (labeltool.propose.tiny): its masks mean
    nothing, so the run must stop early (low confidence or the two objects merging), and what it
    stored before the stop is marked with the SAM 2 method and a confidence."""
    from labeltool.propose.sam2_backend import Sam2Segmenter
    from labeltool.propose.tiny import save_sam2
    from labeltool.refine.propagate import LEFT_VIEW, LOW_CONFIDENCE, MERGED

    save_sam2(tmp_path / "sam2", size="tiny")
    seg = Sam2Segmenter.from_pretrained(str(tmp_path / "sam2"), "cpu")
    eve, vid = users["eve"], videos[B]
    res = propagate(ui_store, eve, vid, 2, "left", 5, segmenter=seg)
    assert res.method.startswith("sam2-video:")
    assert res.stop in (LOW_CONFIDENCE, MERGED, LEFT_VIEW) and res.stopped_at is not None, res
    for index in res.outcomes:
        rec = _stored(ui_store, vid, index, "left")
        assert rec.flags["propagate_method"] == res.method and 0 <= rec.flags["propagation_confidence"] <= 1
    assert all(_stored(ui_store, vid, i, "left").source == "test-fixture" for i in range(res.stopped_at, 8))
