"""Gold frames: marking, a resident's own gold lane (never the reference), scores against gold."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.curate import actions, history
from labeltool.curate.actions import ActionError
from labeltool.curate.gold import gold_lane, mark_from_page, mark_gold, parse_frames, pick_gold, timeline_gold
from labeltool.curate.queue import frame_items_for, visible_videos
from labeltool.record import LabelStatus
from labeltool.review.gold import WRONG_IOU, gold_report
from labeltool.store.videos import get_frame
from tests.curate.builders import stored_label

B = "Suturing_B001"
GOLD = 7


def _reference(store, lead, vid, index, synth_dir) -> dict[str, np.ndarray]:
    """The lead labels a frame in lane 0 from the ground truth and accepts it: a reference."""
    from labeltool.synth import load_ground_truth

    gt = load_ground_truth(synth_dir, B)
    view = actions.load_view(store, lead, vid, index)
    masks = {}
    for ti, tool in enumerate(("left", "right")):
        masks[tool] = gt.mask(view.source_index, ti)
        actions.save_mask(store, lead, vid, index, tool, view.versions[tool], masks[tool])
    view = actions.load_view(store, lead, vid, index)
    actions.set_frame_status(store, lead, vid, index, view.versions, "accepted")
    return masks


def test_parse_frames():
    assert parse_frames("3, 5,10-12") == [3, 5, 10, 11, 12]
    with pytest.raises(ValueError, match="not a frame number"):
        parse_frames("3,x")
    with pytest.raises(ValueError, match="low to high"):
        parse_frames("9-4")


def test_only_reference_frames_become_gold_and_only_leads_mark_them_from_the_page(ui_store, users, videos):
    with pytest.raises(ActionError, match=r"frame 3: left is proposed, right is proposed.*correct and accept"):
        mark_gold(ui_store, B, [3], added_by="leo")
    with pytest.raises(ActionError, match="frame 99: frame 99 does not exist"):
        mark_gold(ui_store, B, [99], added_by="leo")
    with pytest.raises(ActionError, match="only a lead"):
        mark_from_page(ui_store, users["eve"], videos[B], 3)
    assert timeline_gold(ui_store, users["leo"], videos[B]) == set()


def test_a_resident_labels_a_gold_frame_in_their_own_lane_and_never_sees_the_reference(ui_store, users, videos,
                                                                                      synth_dir):
    from labeltool.curate.propagation import propagate

    leo, rita, remy, vid = users["leo"], users["rita"], users["remy"], videos[B]
    ref = _reference(ui_store, leo, vid, GOLD, synth_dir)
    assert "frame 7 is gold" in mark_from_page(ui_store, leo, vid, GOLD)
    reference_rle = stored_label(ui_store, vid, GOLD, "left").rle
    machine = stored_label(ui_store, vid, GOLD, "left", lane=1)  # nothing in lane 1 yet
    assert machine is None

    for resident in (rita, remy):  # lane 0 and lane 1 holders of B001
        view = actions.load_view(ui_store, resident, vid, GOLD)
        assert view.lane in (0, 1)  # what the page shows: the lane they hold, nothing marks the frame
        assert all(rec.version == 0 and rec.status is LabelStatus.PROPOSED and rec.source == "test-fixture"
                   for rec in view.labels.values())
        assert view.labels["left"].rle != reference_rle

    # rita edits and accepts: her gold lane changes, lane 0 (the reference) does not
    view = actions.load_view(ui_store, rita, vid, GOLD)
    moved = np.roll(ref["left"], 12, axis=1)
    actions.save_mask(ui_store, rita, vid, GOLD, "left", view.versions["left"], moved)
    assert stored_label(ui_store, vid, GOLD, "left").rle == reference_rle
    mine = stored_label(ui_store, vid, GOLD, "left", lane=gold_lane(rita.id))
    assert mine.status is LabelStatus.CORRECTED and mine.author == "rita"
    view = actions.load_view(ui_store, rita, vid, GOLD)
    undone = history.undo(ui_store, rita, vid, GOLD, view.versions)
    assert undone.changed and stored_label(ui_store, vid, GOLD, "left").rle == reference_rle
    history.redo(ui_store, rita, vid, GOLD, actions.load_view(ui_store, rita, vid, GOLD).versions)
    view = actions.load_view(ui_store, rita, vid, GOLD)
    actions.set_frame_status(ui_store, rita, vid, GOLD, view.versions, "accepted")

    # a propagation through the gold frame writes into her gold lane, never lane 0
    propagate(ui_store, rita, vid, GOLD - 2, "right", 3)
    assert stored_label(ui_store, vid, GOLD, "right").status is LabelStatus.ACCEPTED  # the reference, untouched
    assert stored_label(ui_store, vid, GOLD, "right", lane=gold_lane(rita.id)).status is LabelStatus.ACCEPTED

    # the queue and timeline show her own state there, unmarked; leads see the gold mark
    items = ui_store.read(lambda s: {it.index: it for it in frame_items_for(s, rita, vid)})
    assert items[GOLD].status == {"left": "accepted", "right": "accepted"}
    remy_items = ui_store.read(lambda s: {it.index: it for it in frame_items_for(s, remy, vid)})
    assert remy_items[GOLD].status == {"left": None, "right": None}  # remy has not labelled it
    assert timeline_gold(ui_store, rita, vid) == set()
    gold_id = ui_store.read(lambda s: get_frame(s, vid, GOLD).id)
    assert timeline_gold(ui_store, leo, vid) == {gold_id}
    rita_video = next(v for v in ui_store.read(lambda s: visible_videos(s, rita)) if v.video_id == vid)
    assert rita_video.done == sum(1 for it in items.values() if it.done)

    # scored: the left mask 12 px off, the right one accepted as the machine proposed it
    report = gold_report(ui_store)
    assert report["gold_frames"] == 1
    rows = {r["tool"]: r for r in report["rows"] if r["resident"] == "rita"}
    assert set(rows) == {"left", "right"} and all(r["frame"] == GOLD for r in rows.values())
    from labeltool.masks import mask_iou

    assert rows["left"]["iou"] == pytest.approx(mask_iou(moved, ref["left"]), abs=1e-3)
    assert rows["left"]["link"] == f"/?video={vid}&frame={GOLD}"
    (summary,) = [s for s in report["by_resident"] if s["resident"] == "rita"]
    assert summary["n"] == 2 and summary["wrong"] == sum(r["wrong"] for r in rows.values())
    assert [s["resident"] for s in report["over_time"]] == ["rita"] and report["over_time"][0]["n"] == 2
    assert all(r["iou"] < WRONG_IOU or r["tip_px"] > 10 for r in report["wrong"])
    assert "remy" not in {r["resident"] for r in report["rows"]}  # nothing of his to score yet


def test_sample_gold_marks_a_share_of_each_videos_reference_frames(ui_store, users, videos, synth_dir):
    leo, vid = users["leo"], videos[B]
    for index in (2, 11, 20, 26):
        _reference(ui_store, leo, vid, index, synth_dir)
    with pytest.raises(ValueError, match="0 to 50%"):
        pick_gold(ui_store, 0.9)
    picked = pick_gold(ui_store, 0.1, seed=3)  # 10% of 30 frames: 3 of the 4 reference frames
    assert list(picked) == [B] and len(picked[B]) == 3 and set(picked[B]) <= {2, 11, 20, 26}
    assert pick_gold(ui_store, 0.1, seed=3) == {}  # already enough gold in B001; nothing else qualifies
