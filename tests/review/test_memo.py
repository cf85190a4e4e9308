"""The report's IoU memo: a warm report is the cold report, and recomputes only what changed."""

from datetime import datetime

from labeltool.record import LabelStatus
from labeltool.review import build_report
from labeltool.review.memo import IouMemo
from tests.review.builders import _save, at, tool_mask

NOW = datetime(2025, 3, 5, 9, 0)


def test_a_warm_report_is_the_cold_report_after_saves_in_both_lanes(review_store):
    memo = IouMemo()
    first = build_report(review_store, memo=memo, now=NOW)
    assert first == build_report(review_store, now=NOW)
    cold_pairs = memo.computed
    assert cold_pairs == len(memo) > 0  # corrections, effort and agreement pairs, each computed once
    assert build_report(review_store, memo=memo, now=NOW) == first and memo.computed == cold_pairs  # nothing changed

    def more(s):  # ana moves a curated mask; ben accepts his lane-1 correction; ben redraws D001 frame 1
        _save(s, "Suturing_B001", 0, "right", user="ana", action="edit", status=LabelStatus.ACCEPTED,
              mask=tool_mask(9, 14), tip=(12.0, 9.0), when=at(13, 0))
        _save(s, "Suturing_B001", 0, "right", user="ben", lane=1, action="accept", status=LabelStatus.ACCEPTED,
              when=at(13, 5))
        _save(s, "Suturing_D001", 1, "right", user="ben", action="edit", status=LabelStatus.CORRECTED,
              mask=tool_mask(8, 12), tip=(11.0, 9.0), when=at(13, 10))

    review_store.write(more)
    warm = build_report(review_store, memo=memo, now=NOW)
    cold = build_report(review_store, now=NOW)
    assert warm == cold and warm != first
    # only the changed pairs are computed: B001 frame 0 right's correction (its effort pair is the same
    # key), its agreement (both lanes moved: one new pair), D001 frame 1 right's new correction
    assert memo.computed - cold_pairs == 3
    assert len(memo) == cold_pairs + 1  # the pairs of the last report only: the replaced ones are dropped
    assert IouMemo().computed == 0
