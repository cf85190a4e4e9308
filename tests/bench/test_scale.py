"""The scale store builder (bench/scale) writes what a lab's store holds, and the hot paths
on such a store use indexes: no full scan of labels or revisions (EXPLAIN / EXPLAIN QUERY PLAN).

One small store per engine (4 videos of ~180-270 frames from a pool of 2 one-second videos:
every kind of row the full-size store has); plans are checked on SQLite without statistics
and on PostgreSQL with sequential scans disabled, so they do not depend on the store's size.
No timings here: those are ``python -m bench scale``'s.
"""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import func, select

from bench.scale.builder import RESIDENTS, ScaleSpec, build_store, pool_walk, trials
from bench.scale.pool import render_pool
from labeltool.masks import rle_to_mask
from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.models import (
    Assignment,
    DepthCache,
    Frame,
    FrameSelection,
    Label,
    Proposal,
    Revision,
    Run,
    User,
    Video,
)
from tests.bench.plans import captured, full_scans

pytestmark = pytest.mark.slow  # one frame pool rendered and one store built per engine (module fixtures)

SPEC = ScaleSpec(4, length_scale=0.1, frames_per_video=20)


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    return render_pool(tmp_path_factory.mktemp("pool"), n_videos=2, seconds=1.0)


@pytest.fixture(scope="module")
def depth_dir(tmp_path_factory) -> str:
    """The depth model folder whose path keys the depth cache (the maps come from the pool)."""
    return str(tmp_path_factory.mktemp("depth-model"))


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def built(request, pool, depth_dir, tmp_path_factory):
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('scale') / 'store.db'}"
    else:
        url = request.getfixturevalue("pg_server").new_database()
    info = build_store(url, SPEC, pool, depth_model_dir=depth_dir)
    store = Store.open(url)
    yield store, info
    store.close()


def _count(store, stmt) -> int:
    return int(store.read(lambda s: s.scalar(stmt)))


def test_videos_frames_and_a_finished_run(built):
    store, info = built
    lengths = [SPEC.length(i) for i in range(SPEC.n_videos)]
    assert info.frames == sum(lengths) and info.rows["frames"] == sum(lengths)
    names = store.read(lambda s: s.execute(select(Video.name, Video.frame_count).order_by(Video.id)).all())
    assert [tuple(r) for r in names] == [(t[0], n) for t, n in zip(trials(SPEC.n_videos), lengths)]
    assert info.rows["frame_images"] == info.frames and info.rows["kinematics"] == info.frames
    run = store.read(lambda s: s.scalars(select(Run)).one())
    assert (run.proposer, run.status, run.frames_done) == ("classical", "finished", info.frames)
    # one proposal and one lane-0 label per frame and tool
    assert info.rows["proposals"] == 2 * info.frames
    assert _count(store, select(func.count()).select_from(Label).where(Label.lane == 0)) == 2 * info.frames


def test_proposal_flags_are_the_payloads(built):
    store, _info = built
    rows = store.read(lambda s: s.execute(select(Proposal.flags, Proposal.payload)).all())
    assert rows and all(flags == payload["flags"] for flags, payload in rows)
    assert any(flags["iou_prev"] is not None for flags, _p in rows)


def test_sample_assignments_and_the_residents_work(built, pool):
    store, info = built

    def read(s):
        picked = s.scalars(select(Assignment.video_id).where(Assignment.lane == 0, Assignment.active.is_(True))).all()
        second = s.scalars(select(Assignment.video_id).where(Assignment.lane == 1)).all()
        selected = s.execute(select(Frame.id, Frame.video_id, Frame.index).join(
            FrameSelection, FrameSelection.frame_id == Frame.id).where(FrameSelection.batch == "scale-build")).all()
        labels = s.execute(select(Label.frame_id, Label.lane, Label.status, Label.tool, Label.rle_counts,
                                  Label.height, Label.width)).all()
        return picked, second, selected, labels

    picked, second, selected, labels = store.read(read)
    assert len(picked) == SPEC.n_sample and len(second) == -(-SPEC.n_sample // 5)
    assert set(second) <= set(picked)
    assert len(selected) == SPEC.n_sample * SPEC.frames_per_video
    human = set(LabelStatus.values(LabelStatus.HUMAN))
    status = {(f, lane, tool): st for f, lane, st, tool, *_ in labels}
    for fid, vid, _index in selected:  # every selected frame is done in lane 0, and in lane 1 where assigned
        for lane in (0, 1) if vid in second else (0,):
            assert {status[(fid, lane, t)] for t in ("left", "right")} <= human | {LabelStatus.REJECTED.value}
    done = {f for (f, lane, _t), st in status.items() if lane == 0 and st in human}
    assert info.rows["human frames"] >= len(done) > len(selected)  # the stretch too
    # a corrected lane-0 mask is the pool's ground truth of the frame it shows
    order = {name: i for i, (name, _s, _k) in enumerate(trials(SPEC.n_videos))}
    frames = store.read(lambda s: {f.id: (f.index, s.get(Video, f.video_id)) for f in s.scalars(select(Frame))})
    checked = 0
    for fid, lane, st, tool, counts, h, w in labels:
        if lane == 0 and st == LabelStatus.ACCEPTED.value and checked < 20:
            index, video = frames[fid]
            p = int(pool_walk(pool, order[video.name], video.frame_count)[index])
            mask = rle_to_mask({"counts": counts, "size": [h, w]})
            assert np.array_equal(mask, pool.masks[p, 0 if tool == "left" else 1])
            checked += 1
    assert checked == 20


def test_revisions_by_residents_in_working_hours_and_the_depth_cache(built):
    store, info = built

    def read(s):
        rows = s.execute(select(User.name, Revision.created_at).join(User, User.id == Revision.user_id)).all()
        machine = s.scalar(select(func.count()).select_from(Revision).where(Revision.user_id.is_(None)))
        depth = s.scalar(select(func.count()).select_from(DepthCache))
        labelled = s.scalar(select(func.count(func.distinct(Label.frame_id))).where(
            Label.lane == 0, Label.status.in_(LabelStatus.values(LabelStatus.HUMAN))))
        return rows, machine, depth, labelled

    rows, machine, depth, labelled = store.read(read)
    assert {name for name, _t in rows} <= set(RESIDENTS) and len({name for name, _t in rows}) >= 2
    assert len(rows) == info.rows["human changes"]
    assert all(t.weekday() < 5 and 8 <= t.hour <= 18 for _n, t in rows)
    assert machine >= 2 * info.frames  # every proposal's "propose" revision
    assert depth == labelled > 0


def test_done_counts_in_one_query_agree_with_each_frames_labels(built):
    from labeltool.curate.service import done_frame_counts

    store, _info = built
    done = set(LabelStatus.values(LabelStatus.DONE))

    def read(s):
        return done_frame_counts(s), s.execute(
            select(Frame.video_id, Label.frame_id, Label.lane, Label.status).join(Frame, Frame.id == Label.frame_id)).all()

    counts, rows = store.read(read)
    per_frame: dict[tuple[int, int, int], list[str]] = {}
    for vid, fid, lane, st in rows:
        per_frame.setdefault((vid, lane, fid), []).append(st)
    expected: dict[tuple[int, int], int] = {}
    for (vid, lane, _fid), statuses in per_frame.items():
        if len(statuses) == 2 and set(statuses) <= done:
            expected[(vid, lane)] = expected.get((vid, lane), 0) + 1
    assert counts == expected and any(lane == 1 for _v, lane in counts)


def test_the_queue_cache_answers_what_frame_items_would(built):
    """After saves in both lanes and a new sample, the cache re-reads what changed and agrees."""
    from labeltool.curate.frames import current_records
    from labeltool.curate.queue import QueueCache, frame_items
    from labeltool.store.labels import save_label

    store, _info = built
    cache = QueueCache()
    pairs = store.read(lambda s: [tuple(r) for r in s.execute(
        select(Assignment.video_id, Assignment.lane).where(Assignment.active.is_(True)).order_by(Assignment.id))])

    def agree() -> None:
        for vid, lane in pairs:
            got = store.read(lambda s, vid=vid, lane=lane: cache.items(s, vid, lane))
            assert got == store.read(lambda s, vid=vid, lane=lane: frame_items(s, vid, lane)), (vid, lane)

    agree()
    lane1 = [p for p in pairs if p[1] == 1]
    assert lane1
    for vid, lane in [pairs[0], lane1[0]]:
        def change(s, vid=vid, lane=lane) -> None:
            uid = s.scalar(select(User.id).where(User.name == RESIDENTS[0]))
            for frame in s.scalars(select(Frame).where(Frame.video_id == vid).order_by(Frame.index).limit(3)):
                cur = current_records(s, frame, lane)["left"]
                save_label(s, cur.with_changes(status=LabelStatus.REJECTED), frame_id=frame.id,
                           expected_version=cur.version, user_id=uid, action="reject", lane=lane)

        store.write(change)
    agree()
    _sample(store)  # new selections: the cache recomputes those videos
    agree()


def _resident_session(store):
    from bench.scale.ops import busiest_resident, request_for
    from labeltool.ui.handlers import UiHandlers

    h = UiHandlers(store)
    req = request_for(store, busiest_resident(store))
    screen = h.on_load("left", None, req)
    page = screen.view
    for _ in range(3):
        page = h.on_step(page, "left", None, +1, req).view or page
    h.on_queue(page, req)
    h.on_status(page, "left", None, "accepted", req)
    h.on_queue(page, req)


def _lead(store):
    from click.testing import CliRunner

    from bench.scale.ops import request_for
    from labeltool.cli import cli
    from labeltool.ui.dashboard import dashboard_charts, dashboard_outputs

    req = request_for(store, "lead")
    dashboard_outputs(store, req)
    dashboard_charts(store, req)
    result = CliRunner().invoke(cli, ["--db", store.engine.url.render_as_string(hide_password=False),
                                      "progress", "--json"], catch_exceptions=False)
    assert result.exit_code == 0, result.output[-2000:]


def _sample(store):
    import uuid

    from labeltool.sample import SampleOptions, assign_videos, run_sample

    batch = f"again-{uuid.uuid4().hex[:6]}"
    run_sample(store, SampleOptions(n=1, n_val=0, seed=1, include_picked=True, batch=batch,
                                    frames_per_video=SPEC.frames_per_video))
    store.write(lambda s: assign_videos(s, list(RESIDENTS), batch=batch))


def test_the_plan_check_sees_a_full_scan(built):
    store, _info = built
    with captured(store) as statements:
        store.read(lambda s: s.scalar(select(func.count()).select_from(Label).where(Label.score > 0.5)))
        store.read(lambda s: s.scalar(select(func.count()).select_from(Label).where(Label.frame_id == 1)))
    scans = full_scans(store, statements, ("labels", "revisions"))
    assert len(scans) == 1 and "score" in scans[0][1]  # no index on score; frame_id has one


@pytest.mark.parametrize("work", [_lead, _resident_session, _sample])
def test_hot_paths_scan_no_labels_or_revisions(built, work):
    store, _info = built
    with captured(store) as statements:
        work(store)
    assert any("labels" in s for s, _p in statements)
    assert full_scans(store, statements, ("labels", "revisions")) == []
