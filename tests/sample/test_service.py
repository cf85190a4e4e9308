"""`run_sample` on seeded stores: decisions, splits, frames, exclusions, determinism, errors."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from sqlalchemy import func, select

from labeltool.record import LabelRecord, LabelStatus
from labeltool.sample import SampleError, SampleOptions, plan_sample, run_sample
from labeltool.store import Store
from labeltool.store.labels import save_label
from labeltool.store.models import Frame, FrameSelection, SamplingDecision, Video
from labeltool.store.users import add_user
from tests.sample.builders import add_videos, expected_difficulty, tool_mask, video_specs


def _count(store, model):
    return store.read(lambda s: s.scalar(select(func.count()).select_from(model)))


def test_sample_writes_every_decision_split_and_frames(sample_store, sample_specs):
    plan = run_sample(sample_store, SampleOptions(n=15, n_val=5, seed=4, frames_per_video=4, batch="b1"))
    decisions = sample_store.read(lambda s: list(s.scalars(select(SamplingDecision))))
    assert len(decisions) == 40 and {d.batch for d in decisions} == {"b1"}
    picked = [d for d in decisions if d.picked]
    assert len(picked) == 15 and sum(d.split == "val" for d in picked) == 5
    assert all(d.split is None for d in decisions if not d.picked)
    # the zero-shot figures stored in each reason equal the hand-computed difficulty
    spec = {s.name: s for s in sample_specs}
    names = sample_store.read(lambda s: dict(s.execute(select(Video.id, Video.name)).all()))
    for d in decisions:
        assert d.reason["difficulty"] == pytest.approx(expected_difficulty(spec[names[d.video_id]]), abs=1e-4)
        assert d.reason["why"] and d.stratum.count("/") == 2 and d.seed == 4
    splits = sample_store.read(lambda s: dict(s.execute(select(Video.name, Video.split)).all()))
    assert {n: s for n, s in splits.items() if s} == {d.name: d.split for d in plan.picked}
    # 4 frames per picked video (8 stored frames): 3 spread + 1 hard
    sel = sample_store.read(
        lambda s: s.execute(select(FrameSelection.reason, func.count()).group_by(FrameSelection.reason)).all())
    assert dict(sel) == {"spread": 45, "hard": 15}


def test_strata_coverage_and_balance(sample_store):
    plan = run_sample(sample_store, SampleOptions(n=15, n_val=5, seed=0), dry_run=True)
    assert plan.levels == ("skill", "difficulty")  # 24 skill x surgeon x bin strata > 15 seats
    strata = {d.stratum for d in plan.decisions}
    assert len(strata) == 9 and {d.stratum for d in plan.picked} == strata  # every stratum gets a video
    assert {d.skill for d in plan.picked if d.split == "val"} == {"N", "I", "E"}
    assert {d.bin for d in plan.picked if d.split == "val"} == {"easy", "medium", "hard"}
    surgeons = [d.surgeon for d in plan.picked]
    assert max(surgeons.count(g) for g in set(surgeons)) <= 2  # 15 seats spread over 8 surgeons


def test_same_seed_same_sample_and_dry_run_writes_nothing(sample_store):
    opts = SampleOptions(n=12, n_val=4, seed=9)
    a = run_sample(sample_store, opts, dry_run=True)
    b = run_sample(sample_store, opts, dry_run=True)
    assert a.table() == b.table()
    assert _count(sample_store, SamplingDecision) == 0 and _count(sample_store, FrameSelection) == 0
    others = {tuple(d.name for d in run_sample(sample_store, SampleOptions(n=12, n_val=4, seed=s), dry_run=True).picked)
              for s in range(5)}
    assert len(others) > 1  # the seed matters


def test_exclusions_annotated_and_earlier_batches(sample_store):
    def annotate(s):
        user = add_user(s, "ana", "resident", "password1")
        frame = s.scalar(select(Frame).join(Video).where(Video.name == "Suturing_C001", Frame.index == 0))
        rec = LabelRecord.from_mask(tool_mask(1, 6), tool="left", tip_xy=(5.0, 9.0), status=LabelStatus.CORRECTED)
        save_label(s, rec, frame_id=frame.id, expected_version=1, user_id=user.id)

    sample_store.write(annotate)
    first = run_sample(sample_store, SampleOptions(n=10, n_val=3, seed=1, exclude=("Suturing_B001", "D002"), batch="one"))
    by_name = {d.name: d for d in first.decisions}
    assert by_name["Suturing_B001"].excluded == "excluded by --exclude"
    assert by_name["Suturing_D002"].excluded == "excluded by --exclude"  # a trial name works too
    assert by_name["Suturing_C001"].excluded == "already annotated (1 human labels)"
    assert not any(by_name[n].picked for n in ("Suturing_B001", "Suturing_D002", "Suturing_C001"))
    second = run_sample(sample_store, SampleOptions(n=10, n_val=3, seed=1, batch="two"))
    assert not {d.name for d in first.picked} & {d.name for d in second.picked}
    earlier = {p.name for p in first.picked}
    assert all("picked by earlier batch one" in d.reason["why"] for d in second.decisions if d.name in earlier)
    again = run_sample(sample_store, SampleOptions(n=10, n_val=3, seed=1, include_picked=True), dry_run=True)
    assert {d.name for d in again.picked} & ({d.name for d in first.picked} | {d.name for d in second.picked})


@pytest.mark.parametrize(
    "options, message",
    [
        (SampleOptions(n=41, n_val=5), "asked for 41 videos but only 40 can be sampled"),
        (SampleOptions(n=5, n_val=5), "--val must lie in 0..4"),
        (SampleOptions(n=0), "--n must be at least 1"),
        (SampleOptions(n=5, n_val=1, exclude=("Suturing_Z009",)), "--exclude names no video in the store: Suturing_Z009"),
        (SampleOptions(n=5, n_val=1, hard_fraction=1.5), "--hard-fraction must lie in"),
    ],
)
def test_bad_requests_name_the_fix(sample_store, options, message):
    with pytest.raises(SampleError, match=message.replace("(", r"\(").replace(".", r"\.")):
        run_sample(sample_store, options)
    assert _count(sample_store, SamplingDecision) == 0


def test_a_repeated_batch_name_writes_nothing(sample_store):
    run_sample(sample_store, SampleOptions(n=5, n_val=1, batch="dup"))
    before = (_count(sample_store, SamplingDecision), _count(sample_store, FrameSelection))
    with pytest.raises(SampleError, match="batch 'dup' already exists"):
        run_sample(sample_store, SampleOptions(n=5, n_val=1, batch="dup", include_picked=True))
    assert (_count(sample_store, SamplingDecision), _count(sample_store, FrameSelection)) == before


@pytest.mark.parametrize("n_videos, seed", [(20, 5), (64, 6)])
def test_other_store_sizes(tmp_path, n_videos, seed):
    store = Store.open(f"sqlite:///{tmp_path / 'x.db'}")
    add_videos(store, video_specs(n_videos, seed=seed, frames=4))
    plan = run_sample(store, SampleOptions(n=15, n_val=5, seed=seed, frames_per_video=2))
    candidates = {d.stratum for d in plan.decisions}
    assert {d.stratum for d in plan.picked} == candidates
    assert len(plan.picked) == 15 and sum(d.split == "val" for d in plan.picked) == 5
    store.close()


def test_a_video_without_proposals_is_unscored(store):
    specs = video_specs(6, seed=2, frames=4)
    add_videos(store, specs[:5])
    from labeltool.images import bgr_to_jpeg
    from labeltool.store.videos import insert_video
    from tests.sample.builders import H, W, new_video

    store.write(lambda s: insert_video(s, new_video(specs[5], bgr_to_jpeg(np.zeros((H, W, 3), np.uint8)))))
    plan = run_sample(store, SampleOptions(n=4, n_val=1, seed=0), dry_run=True)
    lone = next(d for d in plan.decisions if d.name == specs[5].name)
    assert lone.bin == "unscored" and lone.difficulty.value is None


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(1, 30), val_frac=st.floats(0, 0.99), seed=st.integers(0, 999),
       excl=st.sets(st.integers(0, 39), max_size=8))
def test_sampler_properties_on_the_store(sample_store, sample_specs, n, val_frac, seed, excl):
    exclude = tuple(sample_specs[i].name for i in sorted(excl))
    n_val = min(n - 1, int(val_frac * n))
    plan = sample_store.read(lambda s: plan_sample(s, SampleOptions(n=n, n_val=n_val, seed=seed, exclude=exclude)))
    train = {d.name for d in plan.picked if d.split == "train"}
    val = {d.name for d in plan.picked if d.split == "val"}
    assert len(train) + len(val) == n and len(val) == n_val and not train & val
    assert not (train | val) & set(exclude)
    pool = [d for d in plan.decisions if d.excluded is None]
    if n >= len({d.stratum for d in pool}):
        assert {d.stratum for d in plan.picked} == {d.stratum for d in pool}
    again = sample_store.read(lambda s: plan_sample(s, SampleOptions(n=n, n_val=n_val, seed=seed, exclude=exclude)))
    assert again.table() == plan.table()
