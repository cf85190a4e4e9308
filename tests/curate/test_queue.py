"""Who sees which video, and the order frames come up in."""

from __future__ import annotations

import pytest

from labeltool.curate import actions
from labeltool.curate.queue import (
    FrameItem,
    frame_hardness,
    frame_items,
    next_unfinished,
    queue_order,
    visible_videos,
)
from labeltool.curate.users import AccessDenied, lane_for
from labeltool.sample.strata import ProposalSignal, signals_to_frame_difficulty

B, C, D = "Suturing_B001", "Suturing_C001", "Suturing_D001"


def _sig(tool="left", score=None, **flags):
    return ProposalSignal.from_flags(frame_index=0, tool=tool, score=score, flags=flags)


@pytest.mark.parametrize(
    "signals, selected, expected",
    [
        ([], None, 0.0),                                              # nothing known: not hard
        ([_sig(score=0.9)], None, pytest.approx(0.05)),               # confident: mean(1 - 0.9, no tool missing)
        ([_sig(score=0.9, iou_prev=0.3)], None, pytest.approx(0.8 / 3)),  # the mask jumped between frames
        ([_sig(score=0.9, tip_jump_px=80.0)], None, pytest.approx(1.1 / 3)),  # a far tip jump counts 1 at most
        ([_sig(score=0.95, tool_missing=True)], None, pytest.approx(0.525)),  # the proposer lost the tool
        ([_sig(score=0.2, iou_prev=0.9, tip_jump_px=4.0), _sig("right", score=0.6)], None,
         pytest.approx((0.6 + 0.1 + 0.2 + 0.0) / 4)),                # both tools: the means of each signal
        ([_sig(score=0.9)], 0.7, pytest.approx(0.7)),                 # at least the sampler's selection difficulty
    ],
)
def test_frame_hardness_is_the_samplers_frame_difficulty(signals, selected, expected):
    assert frame_hardness(signals, selected) == expected
    if signals:  # one formula: the sampler ranks frames with the very same numbers
        assert frame_hardness(signals) == pytest.approx(signals_to_frame_difficulty(signals)[0])


def _item(index, selected=False, hard=0.0, left=None, right=None, newest=False):
    return FrameItem(index=index, frame_id=index + 100, selected=selected, hardness=hard,
                     status={"left": left, "right": right}, newest=newest)


def test_queue_order_puts_selected_frames_first_then_the_hardest():
    items = [_item(0, hard=0.9), _item(1, selected=True, hard=0.2), _item(2, hard=0.95), _item(3, selected=True, hard=0.7),
             _item(4, hard=0.95)]
    assert [it.index for it in queue_order(items)] == [3, 1, 2, 4, 0]
    items[3] = _item(3, selected=True, hard=0.7, left="accepted", right="absent")  # done
    assert next_unfinished(items).index == 1
    assert next_unfinished(items, current_index=1).index == 2
    assert next_unfinished([_item(0, left="accepted", right="rejected")]) is None


def test_the_newest_batch_comes_before_older_selections():
    # frames 1 and 3 from the first batch, 5 and 6 from a later one (e.g. --rank uncertainty)
    items = [_item(1, selected=True, hard=0.9), _item(3, selected=True, hard=0.2), _item(4, hard=0.99),
             _item(5, selected=True, hard=0.3, newest=True), _item(6, selected=True, hard=0.6, newest=True)]
    assert [it.index for it in queue_order(items)] == [6, 5, 1, 3, 4]


def test_residents_see_their_assignments_sampled_first(ui_store, users):
    rita = ui_store.read(lambda s: visible_videos(s, users["rita"]))
    assert [(v.name, v.picked, v.lane) for v in rita] == [(C, True, 0), (B, False, 0)]
    remy = ui_store.read(lambda s: visible_videos(s, users["remy"]))
    assert [(v.name, v.lane) for v in remy] == [(B, 1), (D, 0)]
    for name in ("eve", "leo"):
        assert [v.name for v in ui_store.read(lambda s, u=users[name]: visible_videos(s, u))] == [C, B, D]


def test_lane_for_refuses_unassigned_residents_and_unknown_videos(ui_store, users, videos):
    assert ui_store.read(lambda s: lane_for(s, users["remy"], videos[B])) == 1
    with pytest.raises(AccessDenied, match="not assigned to you"):
        ui_store.read(lambda s: lane_for(s, users["rita"], videos[D]))
    with pytest.raises(AccessDenied, match="does not exist"):
        ui_store.read(lambda s: lane_for(s, users["leo"], 999))


def test_frame_items_follow_the_store_and_done_counts_update(ui_store, users, videos):
    eve, vid = users["eve"], videos[C]
    items = ui_store.read(lambda s: frame_items(s, vid, 0))
    assert [it.index for it in items] == list(range(30))
    assert {it.index for it in items if it.selected} == set(range(0, 30, 7))  # the fixture's FrameSelection rows
    assert queue_order(items)[0].selected and all(0.0 <= it.hardness <= 1.0 for it in items)
    first = next_unfinished(items)
    view = actions.load_view(ui_store, eve, vid, first.index)
    actions.set_frame_status(ui_store, eve, vid, first.index, view.versions, "accepted")
    items = ui_store.read(lambda s: frame_items(s, vid, 0))
    assert next_unfinished(items).index != first.index
    assert [v.done for v in ui_store.read(lambda s: visible_videos(s, eve)) if v.name == C] == [1]


def test_a_second_annotator_lane_is_ranked_by_the_proposals(ui_store, videos):
    items = ui_store.read(lambda s: frame_items(s, videos[B], 1))
    assert all(it.status == {"left": None, "right": None} for it in items)  # nothing saved in lane 1 yet
    assert max(it.hardness for it in items) > 0.0  # ...but the proposals' scores still rank the frames


def test_pick_list_finds_by_name_caps_the_list_and_keeps_the_open_video():
    from labeltool.curate.queue import VideoItem, pick_list

    items = [VideoItem(video_id=i, name=f"Suturing_{'BC'[i % 2]}{i:03d}", lane=0, picked=False, frames=10, done=0)
             for i in range(250)]
    assert [it.video_id for it in pick_list(items)] == list(range(100))  # the picker's first page
    found = pick_list(items, " c00", limit=3)  # any case, spaces trimmed
    assert [it.name for it in found] == ["Suturing_C001", "Suturing_C003", "Suturing_C005"]
    kept = pick_list(items, "C00", limit=3, keep=200)  # the open video stays listed
    assert [it.video_id for it in kept] == [1, 3, 5, 200]
    assert pick_list(items, "Knot") == [] and pick_list(items, "B2", keep=4)[-1].video_id == 4


def test_the_queue_cache_follows_saves_and_a_writer_whose_clock_lags(ui_store, users, videos):
    """Saves are found from the labels saved since the newest one seen; a save stamped earlier
    (another machine's clock) moves the version sum without showing up there: all are re-read."""
    from datetime import timedelta

    from sqlalchemy import func, select, update

    from labeltool.curate.queue import QueueCache
    from labeltool.store.models import Frame, Label

    eve, vid = users["eve"], videos[C]
    cache = QueueCache()

    def agree() -> list[FrameItem]:
        got = ui_store.read(lambda s: cache.items(s, vid, 0))
        assert got == ui_store.read(lambda s: frame_items(s, vid, 0))
        return got

    agree()
    view = actions.load_view(ui_store, eve, vid, 3)
    actions.set_frame_status(ui_store, eve, vid, 3, view.versions, "accepted")
    assert [it.done for it in agree() if it.index == 3] == [True]

    def lagging(s) -> None:  # frame 5's left label changes, stamped an hour before the newest save
        oldest = s.scalar(select(func.max(Label.updated_at))) - timedelta(hours=1)
        fid = s.scalar(select(Frame.id).where(Frame.video_id == vid, Frame.index == 5))
        s.execute(update(Label).where(Label.frame_id == fid, Label.tool == "left", Label.lane == 0)
                  .values(status="rejected", version=Label.version + 1, updated_at=oldest))

    ui_store.write(lagging)
    assert [it.status["left"] for it in agree() if it.index == 5] == ["rejected"]
