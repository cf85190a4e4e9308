"""Allocation, picks and the split: properties over random strata (hypothesis)."""

import random

import pytest
from hypothesis import given, settings, strategies as st

from labeltool.sample.allocate import Candidate, allocate_seats, pick_videos, round_robin, split_videos

sizes_st = st.dictionaries(st.sampled_from([f"s{i}" for i in range(12)]), st.integers(1, 9), min_size=1)


@settings(max_examples=150, deadline=None)
@given(sizes=sizes_st, frac=st.floats(0, 1), seed=st.integers(0, 10_000))
def test_allocation_properties(sizes, frac, seed):
    total = sum(sizes.values())
    n = round(frac * total)
    seats = allocate_seats(sizes, n, rng=random.Random(seed))
    assert sum(seats.values()) == n
    assert all(0 <= seats[k] <= sizes[k] for k in sizes)
    if n >= len(sizes):  # at least one per non-empty stratum where n allows
        assert all(seats[k] >= 1 for k in sizes)
    for a in sizes:  # a bigger stratum never gets fewer seats
        for b in sizes:
            if sizes[a] > sizes[b]:
                assert seats[a] >= seats[b]
    assert allocate_seats(sizes, n, rng=random.Random(seed)) == seats  # deterministic
    plain = allocate_seats(sizes, n, rng=random.Random(seed), min_one=False)
    assert all(abs(plain[k] - n * sizes[k] / total) < 1 for k in sizes)  # Hamilton: within one seat


@pytest.mark.parametrize(
    "sizes, n, expected",
    [
        ({"a": 6, "b": 3, "c": 1}, 5, {"a": 3, "b": 1, "c": 1}),  # c's quota 0.5 -> 1; a,b share 4 as 6:3 -> 2.67, 1.33
        ({"a": 10, "b": 10}, 4, {"a": 2, "b": 2}),
        ({"a": 5, "b": 0}, 3, {"a": 3, "b": 0}),                  # an empty stratum gets nothing
    ],
)
def test_allocation_by_hand(sizes, n, expected):
    assert allocate_seats(sizes, n, rng=random.Random(0)) == expected


def test_allocation_refuses_more_seats_than_candidates():
    with pytest.raises(ValueError, match="cannot allocate 5 seats over 4"):
        allocate_seats({"a": 4}, 5, rng=random.Random(0))


candidates_st = st.lists(
    st.tuples(st.sampled_from("ABCDE"), st.sampled_from("xyz"), st.sampled_from("NIE")),
    min_size=1, max_size=40,
).map(lambda rows: [Candidate(f"v{i}", f"{s}", (g, k)) for i, (s, g, k) in enumerate(rows)])


@settings(max_examples=100, deadline=None)
@given(cands=candidates_st, frac=st.floats(0, 1), seed=st.integers(0, 1000))
def test_pick_properties(cands, frac, seed):
    n = round(frac * len(cands))
    picks = pick_videos(cands, n, seed=seed)
    assert len(picks.picked) == len(set(picks.picked)) == n
    strata = {c.stratum for c in cands}
    by_name = {c.name: c for c in cands}
    got = {}
    for name in picks.picked:
        got[by_name[name].stratum] = got.get(by_name[name].stratum, 0) + 1
    assert all(got.get(k, 0) == picks.seats[k] for k in strata)
    if n >= len(strata):
        assert set(got) == strata  # every stratum is covered
    shuffled = list(cands)
    random.Random(seed).shuffle(shuffled)
    assert pick_videos(shuffled, n, seed=seed).picked == picks.picked  # input order does not matter


@settings(max_examples=100, deadline=None)
@given(cands=candidates_st, frac=st.floats(0, 1), seed=st.integers(0, 1000))
def test_split_is_a_partition(cands, frac, seed):
    n_val = round(frac * len(cands))
    split = split_videos(cands, n_val, seed=seed)
    assert set(split) == {c.name for c in cands}
    assert sum(v == "val" for v in split.values()) == n_val
    assert set(split.values()) <= {"train", "val"}
    assert split_videos(list(reversed(cands)), n_val, seed=seed) == split


def test_picks_spread_the_left_out_factor():
    # one stratum, three surgeons with 4 videos each: 3 seats go to 3 different surgeons
    cands = [Candidate(f"{g}{i}", "N/*/hard", (g,)) for g in "BGH" for i in range(4)]
    for seed in range(5):
        picked = pick_videos(cands, 3, seed=seed).picked
        assert sorted(p[0] for p in picked) == ["B", "G", "H"]


def test_round_robin_interleaves_groups():
    cands = [Candidate(f"{g}{i}", "s", (g,)) for g in "AB" for i in range(3)]
    order = [c.group[0] for c in round_robin(cands, rng=random.Random(1))]
    assert order in (list("ABABAB"), list("BABABA"))
