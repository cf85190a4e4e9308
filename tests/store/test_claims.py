"""Work claims on SQLite and PostgreSQL: one claim row per video, taken in order, expired claims
taken over, a worker that lost its claim told so, dead local workers' claims reopened."""

from __future__ import annotations

import multiprocessing as mp
import socket

import numpy as np
import pytest

from labeltool.images import bgr_to_jpeg
from labeltool.store import Store, claims
from labeltool.store.models import WorkClaim
from labeltool.store.runs import add_run
from labeltool.store.videos import insert_video
from tests.sample.builders import H, VideoSpec, W, new_video


@pytest.fixture
def run_and_videos(any_store: Store) -> tuple[Store, int, list[int]]:
    """A run and three tiny videos (4, 6 and 8 frames)."""
    jpeg = bgr_to_jpeg(np.zeros((H, W, 3), np.uint8))

    def build(s) -> tuple[int, list[int]]:
        vids = [insert_video(s, new_video(VideoSpec(f"Suturing_B00{i}", "B", 0.0, frames=n), jpeg)).id
                for i, n in enumerate((4, 6, 8), start=1)]
        return add_run(s, proposer="classical", code_version="test").id, vids

    run_id, vids = any_store.write(build)
    return any_store, run_id, vids


def _claims(store: Store, run_id: int) -> list[tuple[int, str, str | None, int]]:
    from sqlalchemy import select

    return store.read(lambda s: [(c.video_id, c.status, c.worker, c.frame_end) for c in
                                 s.scalars(select(WorkClaim).where(WorkClaim.run_id == run_id).order_by(WorkClaim.id))])


def test_one_claim_row_per_video_taken_in_order_until_none_is_left(run_and_videos):
    store, run_id, vids = run_and_videos
    claims.ensure_claims(store, run_id, vids)
    claims.ensure_claims(store, run_id, vids)  # idempotent: a second worker opening the same run
    assert _claims(store, run_id) == [(v, "open", None, n) for v, n in zip(vids, (4, 6, 8))]
    taken = [claims.claim_next(store, run_id, vids, worker=f"w{i}") for i in range(3)]
    assert [c.video_id for c in taken] == vids and len({c.id for c in taken}) == 3  # never the same row twice
    assert claims.claim_next(store, run_id, vids, worker="w9") is None  # all taken
    claims.finish(store, taken[0].id, "w0")
    claims.finish(store, taken[1].id, "not-the-holder")  # only the holder finishes a claim
    assert [st for _, st, _, _ in _claims(store, run_id)] == ["done", "claimed", "claimed"]


def test_an_expired_claim_is_taken_over_and_its_old_holder_cannot_renew_it(run_and_videos):
    store, run_id, vids = run_and_videos
    claims.ensure_claims(store, run_id, vids[:1])
    first = claims.claim_next(store, run_id, vids[:1], worker="crashed", ttl_s=-1.0)  # expired at once
    assert claims.renew(store, first.id, "crashed") is True  # still its own: renewing works
    store.write(lambda s: setattr(s.get(WorkClaim, first.id), "expires_at", first.expires_at))  # expire it again
    second = claims.claim_next(store, run_id, vids[:1], worker="fresh")
    assert second.id == first.id and second.worker == "fresh"
    assert claims.renew(store, first.id, "crashed") is False  # taken over meanwhile
    claims.release(store, second.id, "crashed")  # not the holder: nothing happens
    assert _claims(store, run_id)[0][1:3] == ("claimed", "fresh")
    claims.release(store, second.id, "fresh")  # stopped early: handed back at once
    assert _claims(store, run_id)[0][1:3] == ("open", None)


def _exit_at_once() -> None:
    """A worker process that dies before finishing its video."""


def test_claims_of_dead_workers_on_this_host_are_reopened(run_and_videos):
    store, run_id, vids = run_and_videos
    proc = mp.get_context("spawn").Process(target=_exit_at_once)
    proc.start()
    proc.join(30)
    dead = f"{socket.gethostname()}:{proc.pid}"
    assert not claims.pid_alive(proc.pid) and claims.pid_alive(mp.current_process().pid)
    claims.ensure_claims(store, run_id, vids)
    claims.claim_next(store, run_id, vids, worker=dead)
    claims.claim_next(store, run_id, vids, worker=claims.worker_name())  # this process: alive
    claims.claim_next(store, run_id, vids, worker="elsewhere:1")  # another host: only expiry frees it
    assert claims.release_dead_local(store, run_id) == 1
    assert [(st, w) for _, st, w, _ in _claims(store, run_id)] == [
        ("open", None), ("claimed", claims.worker_name()), ("claimed", "elsewhere:1")]
