"""Difficulty signals, quantile bins and stratum keys, against hand-computed values."""

import pytest

from labeltool.sample.strata import (
    ProposalSignal,
    choose_levels,
    parse_levels,
    quantile_bins,
    signals_to_difficulty,
    signals_to_frame_difficulty,
    stratum_key,
)


def sig(frame, tool="left", score=None, iou=None, jump=None, missing=False):
    return ProposalSignal(frame, tool, score, iou, jump, missing)


def test_video_difficulty_by_hand():
    signals = [
        sig(0, "left", 0.9, None, None), sig(0, "right", 0.7, None, None, missing=True),
        sig(1, "left", 0.8, 0.6, 10.0), sig(1, "right", 0.6, 0.8, 30.0),
    ]
    d = signals_to_difficulty(signals)
    assert d.mean_score == pytest.approx(0.75)
    assert d.mean_iou_prev == pytest.approx(0.7)
    assert d.tip_jitter_px == pytest.approx(20.0)
    assert d.missing_frac == pytest.approx(0.5)  # frame 0 of frames {0, 1} has a tool missing
    # components: 1-0.75, 1-0.7, min(1, 20/20), 0.5
    assert d.value == pytest.approx((0.25 + 0.3 + 1.0 + 0.5) / 4)
    assert (d.n_proposals, d.n_frames) == (4, 2)


@pytest.mark.parametrize(
    "signals, expected",
    [
        ([], None),                                        # no proposals: unscored
        ([sig(0, score=0.6)], 0.2),                        # score 0.6 -> 0.4, missing 0 -> 0.2
        ([sig(0, jump=50.0)], 0.5),                        # jitter saturates at 1, missing 0
        ([sig(0, score=1.0, iou=1.0, jump=0.0)], 0.0),     # a perfect proposal
    ],
)
def test_difficulty_components(signals, expected):
    value = signals_to_difficulty(signals).value
    assert value == (None if expected is None else pytest.approx(expected))


def test_flags_are_read_defensively():
    s = ProposalSignal.from_flags(frame_index=3, tool="left", score=0.5,
                                  flags={"iou_prev": float("nan"), "tip_jump_px": "7", "tool_missing": 1})
    assert (s.score, s.iou_prev, s.tip_jump_px, s.tool_missing) == (0.5, None, 7.0, True)
    assert ProposalSignal.from_flags(frame_index=0, tool="left", score=None, flags=None).tool_missing is False


def test_frame_difficulty_ranks_frames():
    signals = [sig(0, score=0.9), sig(1, score=0.9, missing=True), sig(2, score=0.5, jump=20.0)]
    by_frame = signals_to_frame_difficulty(signals)
    assert by_frame[0] == pytest.approx((0.1 + 0) / 2)
    assert by_frame[1] == pytest.approx((0.1 + 1) / 2)
    assert by_frame[2] == pytest.approx((0.5 + 1.0 + 0) / 3)


def test_quantile_bins_equal_counts_and_ties():
    values = {f"v{i}": i / 10 for i in range(6)}
    bins, edges = quantile_bins(values, 3)
    assert [bins[f"v{i}"] for i in range(6)] == ["easy", "easy", "medium", "medium", "hard", "hard"]
    assert edges == pytest.approx([1 / 6, 1 / 3])
    tied, _ = quantile_bins({"a": 0.5, "b": 0.5, "c": 0.5, "d": None}, 3)
    assert tied == {"a": "easy", "b": "easy", "c": "easy", "d": "unscored"}
    few, edges = quantile_bins({"a": 0.1, "b": 0.9}, 3)  # fewer videos than bins
    assert few == {"a": "easy", "b": "hard"} and len(edges) == 1
    assert quantile_bins({"a": None}, 3) == ({"a": "unscored"}, [])


def test_stratum_keys_and_level_fallbacks():
    assert stratum_key(skill="N", surgeon="B", bin="hard", levels=("skill", "surgeon", "difficulty")) == "N/B/hard"
    assert stratum_key(skill="N", surgeon="B", bin="hard", levels=("difficulty",)) == "*/*/hard"
    facts = [(s, g, b) for s, g in [("N", "B"), ("N", "G"), ("E", "D"), ("I", "C")] for b in ("easy", "hard")]
    assert choose_levels(facts, 8) == ("skill", "surgeon", "difficulty")  # 8 strata fit 8 seats
    assert choose_levels(facts, 6) == ("skill", "difficulty")              # 6 strata
    assert choose_levels(facts, 3) == ("difficulty",)
    assert choose_levels(facts, 1) == ()
    assert parse_levels("difficulty, skill") == ("skill", "difficulty")
    with pytest.raises(ValueError, match="unknown stratum factor"):
        parse_levels("skill,colour")


def test_a_propagations_confidence_is_one_more_component_of_the_frame_difficulty():
    from labeltool.sample.strata import ProposalSignal, frame_difficulty

    plain = ProposalSignal.from_flags(frame_index=0, tool="left", score=None, flags={"iou_prev": 0.9})
    sure = ProposalSignal.from_flags(frame_index=0, tool="left", score=None,
                                     flags={"iou_prev": 0.9, "propagation_confidence": 0.99})
    unsure = ProposalSignal.from_flags(frame_index=0, tool="left", score=None,
                                       flags={"iou_prev": 0.9, "propagation_confidence": 0.2})
    # components: consistency 0.1, missing 0, and (when flagged) propagation 1 - confidence
    assert frame_difficulty([plain]) == pytest.approx((0.1 + 0.0) / 2)
    assert frame_difficulty([sure]) == pytest.approx((0.1 + 0.0 + 0.01) / 3)
    assert frame_difficulty([unsure]) == pytest.approx((0.1 + 0.0 + 0.8) / 3)
    assert frame_difficulty([unsure]) > frame_difficulty([plain]) > frame_difficulty([sure])
