"""Frame picks inside a video: an even spread plus the hardest frames, capped."""

import pytest

from labeltool.sample.frames import pick_frames, spread_indices


@pytest.mark.parametrize(
    "n, k, expected",
    [
        (10, 5, [1, 3, 5, 7, 9]),   # middles of 5 segments of 2 frames
        (10, 1, [5]),
        (3, 10, [0, 1, 2]),         # never more than the frames there are
        (0, 3, []),
    ],
)
def test_spread_indices(n, k, expected):
    assert spread_indices(n, k) == expected


def test_hard_frames_are_the_hardest_with_a_gap():
    difficulty = {i: 0.1 for i in range(20)}
    difficulty.update({12: 0.9, 13: 0.85, 4: 0.8, 17: 0.7})
    picks = pick_frames(20, difficulty, cap=6, hard_fraction=0.5, min_gap=2)
    spread = [p.frame_index for p in picks if p.reason == "spread"]
    hard = [p.frame_index for p in picks if p.reason == "hard"]
    assert spread == [3, 10, 16]       # middles of three segments of 20/3 frames
    assert hard == [4, 12, 17]          # 13 is skipped: it neighbours 12
    assert [p.frame_index for p in picks] == sorted(p.frame_index for p in picks)
    assert next(p.difficulty for p in picks if p.frame_index == 12) == 0.9


def test_cap_and_all_frames():
    assert len(pick_frames(50, {}, cap=10)) == 7  # no difficulty known: only the 7 spread frames
    every = pick_frames(5, {0: 0.3}, cap=None)
    assert [(p.frame_index, p.reason) for p in every] == [(i, "spread") for i in range(5)]
    assert len(pick_frames(5, {}, cap=9)) == 5
    with pytest.raises(ValueError, match="at least 1"):
        pick_frames(5, {}, cap=0)


def test_gap_rule_relaxes_when_frames_run_out():
    difficulty = {0: 0.9, 1: 0.8, 2: 0.7}
    picks = pick_frames(3, difficulty, cap=2, hard_fraction=1.0, min_gap=5)
    assert [p.frame_index for p in picks] == [0, 1]
