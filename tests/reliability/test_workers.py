"""Several `labeltool propose` workers sharing one PostgreSQL store: each frame proposed once."""

from __future__ import annotations

import re
import subprocess
import sys
from datetime import timedelta

from sqlalchemy import func, select

from labeltool.ingest import ingest_path
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import open_run, run_proposer
from labeltool.store import Store, claims
from labeltool.store.models import Frame, Proposal, Run, WorkClaim, utcnow

WORKERS = 3


def _count(store, model, *where):
    return store.read(lambda s: s.scalar(select(func.count()).select_from(model).where(*where)))


def test_three_workers_share_a_run_without_overlap(pg_server, synth_dir):
    url = pg_server.new_database()
    store = Store.open(url)
    assert ingest_path(store, synth_dir).ok
    frames = _count(store, Frame)
    cmd = [sys.executable, "-m", "labeltool.cli", "--db", url, "propose", "--proposer", "classical"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(WORKERS)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0] * WORKERS, [e[-1500:] for _, e in outs]
    done = sum(int(re.search(r"(\d+) frames proposed", o).group(1)) for o, _ in outs)
    assert done == frames  # no frame was computed by two workers
    assert _count(store, Run) == 1
    assert _count(store, Proposal) == 2 * frames
    dupes = store.read(lambda s: s.execute(
        select(Proposal.frame_id, Proposal.tool).group_by(Proposal.frame_id, Proposal.tool)
        .having(func.count() > 1)).all())
    assert dupes == []
    rows = store.read(lambda s: list(s.scalars(select(WorkClaim))))
    assert len(rows) == 3 and {r.status for r in rows} == {"done"}
    store.close()


def test_an_expired_claim_of_a_crashed_worker_is_taken_over(pg_server, synth_dir):
    url = pg_server.new_database()
    store = Store.open(url)
    assert ingest_path(store, synth_dir).ok
    proposer = build_proposer("classical")
    run_id, _ = open_run(store, proposer)
    video_ids = store.read(lambda s: list(s.scalars(select(Frame.video_id).distinct())))
    claims.ensure_claims(store, run_id, video_ids)
    first = claims.claim_next(store, run_id, video_ids, "other-host:1", ttl_s=60)
    second = claims.claim_next(store, run_id, video_ids, "other-host:2", ttl_s=60)
    assert first.video_id != second.video_id  # SKIP LOCKED / status: never the same video
    def expire(s):
        s.get(WorkClaim, first.id).expires_at = utcnow() - timedelta(seconds=1)
    store.write(expire)
    assert not claims.renew(store, second.id, "other-host:3")  # not its claim
    summary = run_proposer(store, proposer)
    # the live claim of other-host:2 is left alone, the expired one is taken over
    per_video = {vid: _count(store, Proposal, Proposal.frame_id.in_(select(Frame.id).where(Frame.video_id == vid)))
                 for vid in video_ids}
    assert per_video[second.video_id] == 0
    assert all(n > 0 for vid, n in per_video.items() if vid != second.video_id)
    assert summary.frames_done == _count(store, Frame) - _count(store, Frame, Frame.video_id == second.video_id)
    assert store.read(lambda s: s.get(Run, run_id).status) == "running"  # resumable, one video left
    store.close()
