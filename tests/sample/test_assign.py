"""Balanced assignment (greedy LPT), lanes and reassignment on a sampled store."""

import pytest
from sqlalchemy import select

from labeltool.sample import SampleError, SampleOptions, assign_videos, lpt_assign, reassign_video, run_sample
from labeltool.store.models import Assignment, User, Video
from labeltool.store.users import UnknownUser, add_user


def test_lpt_by_hand():
    loads = {"a": 7, "b": 5, "c": 4, "d": 3, "e": 3}
    # 7->r1, 5->r2, 4->r2 (5<7), 3->r1 (7<9), 3->r2? loads r1=10, r2=9 -> r2
    assert lpt_assign(loads, ["r1", "r2"]) == {"a": "r1", "b": "r2", "c": "r2", "d": "r1", "e": "r2"}
    assert lpt_assign({"a": 1}, ["r1", "r2"], start={"r1": 5}) == {"a": "r2"}
    assert lpt_assign({"a": 1}, ["r1", "r2"], forbidden={"a": {"r1"}}) == {"a": "r2"}
    with pytest.raises(ValueError, match="already annotates a in another lane"):
        lpt_assign({"a": 1}, ["r1"], forbidden={"a": {"r1"}})


@pytest.fixture
def sampled(sample_store):
    run_sample(sample_store, SampleOptions(n=9, n_val=3, seed=2, frames_per_video=None, batch="b"))

    def users(s):
        for name in ("ana", "ben", "cho"):
            add_user(s, name, "resident", "password1")

    sample_store.write(users)
    return sample_store


def _active(store):
    def q(s):
        rows = s.execute(
            select(Video.name, User.name, Assignment.lane)
            .join(Video, Video.id == Assignment.video_id).join(User, User.id == Assignment.user_id)
            .where(Assignment.active.is_(True))
        ).all()
        return {(v, lane): u for v, u, lane in rows}

    return store.read(q)


def test_assign_balances_frames_and_keeps_existing(sampled):
    result = sampled.write(lambda s: assign_videos(s, ["ana", "ben", "cho"]))
    assert len(result.new) == 9 and not result.kept
    assert result.loads() == {"ana": 24, "ben": 24, "cho": 24}  # 9 videos x 8 frames over 3
    again = sampled.write(lambda s: assign_videos(s, ["ana", "ben", "cho"]))
    assert not again.new and again.kept == result.new
    lane1 = sampled.write(lambda s: assign_videos(s, ["ana", "ben"], lane=1))
    assert len(lane1.new) == 9
    active = _active(sampled)
    assert all(active[(v, 0)] != active[(v, 1)] for v in result.new)  # never the same person twice


def test_reassign_moves_one_video(sampled):
    result = sampled.write(lambda s: assign_videos(s, ["ana", "ben"]))
    video = next(v for v, who in result.new.items() if who == "ana")
    old, new = sampled.write(lambda s: reassign_video(s, video, "cho"))
    assert (old, new) == ("ana", "cho")
    assert _active(sampled)[(video, 0)] == "cho"
    assert sampled.write(lambda s: reassign_video(s, video, "ana")) == ("cho", "ana")  # the old row is reused
    other = next(v for v, who in result.new.items() if who == "ben")
    sampled.write(lambda s: reassign_video(s, other, "cho", lane=1))
    with pytest.raises(SampleError, match="cho already annotates .* in lane 1"):
        sampled.write(lambda s: reassign_video(s, other, "cho", lane=0))


def test_assign_errors(sample_store, sampled):
    with pytest.raises(UnknownUser, match="unknown user 'zed'; add it with: labeltool users add zed"):
        sampled.write(lambda s: assign_videos(s, ["ana", "zed"]))
    assert _active(sampled) == {}  # nothing half-written
    with pytest.raises(SampleError, match="name at least one resident"):
        sampled.write(lambda s: assign_videos(s, [" "]))
    with pytest.raises(SampleError, match="no picked videos in batch 'nope'"):
        sampled.write(lambda s: assign_videos(s, ["ana"], batch="nope"))
