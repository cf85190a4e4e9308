"""SIGKILL `labeltool propose` 20 times mid-run: whole frames only, one run, the rerun completes.

Kill points are counted in frames, not seconds: each worker is killed once the store shows a
randomly chosen number of further frames proposed, so every kill lands in proposing work
whatever the machine's speed.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from collections import Counter

from sqlalchemy import func, select

from labeltool.store import Store
from labeltool.store.models import Frame, Label, Proposal, Run
from tests.db import copy_db

KILLS = 20


def _propose_cmd(url: str) -> list[str]:
    return [sys.executable, "-m", "labeltool.cli", "--db", url, "propose", "--proposer", "classical"]


def _frames_proposed(store: Store) -> int:
    return store.read(lambda s: s.scalar(select(func.count(func.distinct(Proposal.frame_id)))))


def _assert_whole_frames(store: Store) -> int:
    """One run; every frame has both tools' proposals and labels, or neither. Returns frames done."""
    def check(s):
        assert s.scalar(select(func.count()).select_from(Run)) <= 1
        props = Counter(s.execute(select(Proposal.frame_id, Proposal.tool)).all())
        assert all(n == 1 for n in props.values()), "a frame/tool proposed twice"
        per_frame = Counter(fid for fid, _ in props)
        assert set(per_frame.values()) <= {2}, "a frame with one tool only"
        labels = Counter(s.execute(select(Label.frame_id).where(Label.lane == 0)).scalars())
        assert labels == per_frame, "labels and proposals disagree"
        return len(per_frame)
    return store.read(check)


def test_sigkill_during_propose_twenty_times(ingested_db, tmp_path):
    db = tmp_path / "kill.db"
    copy_db(ingested_db, db)
    url = f"sqlite:///{db}"
    store = Store.open(url)
    total = store.read(lambda s: s.scalar(select(func.count()).select_from(Frame)))
    rng = random.Random(11)
    killed, resets = 0, 0
    try:
        while killed < KILLS:
            done = _assert_whole_frames(store)
            target = done + rng.randint(1, 15)
            if target >= total:  # too close to the end to kill mid-run: start again
                store.close()
                copy_db(ingested_db, db)
                store, resets = Store.open(url), resets + 1
                continue
            proc = subprocess.Popen(_propose_cmd(url), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            deadline = time.monotonic() + 120
            while _frames_proposed(store) < target and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
            assert proc.poll() is None, f"worker ended before frame {target}: {proc.stderr.read()[-2000:]!r}"
            proc.send_signal(signal.SIGKILL)
            proc.wait(60)
            killed += 1
            assert _assert_whole_frames(store) >= target
        rerun = subprocess.run(_propose_cmd(url), capture_output=True, text=True, timeout=300)
        assert rerun.returncode == 0, rerun.stderr[-2000:]
        assert _assert_whole_frames(store) == total
        run = store.read(lambda s: s.scalars(select(Run)).one())
        assert run.status == "finished" and run.frames_done == total
        assert resets >= 1  # the loop went through whole runs, killed at many points of each
    finally:
        store.close()
