"""SIGKILL `labeltool ingest` at random points, 20 times: the rerun completes, no duplicates."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

from sqlalchemy import func, select

from labeltool.store import Store
from labeltool.store.models import Frame, FrameImage, Kinematics, Video
from tests.ingest.builders import make_jigsaws

KILLS = 20


def _ingest_cmd(url, root):
    return [sys.executable, "-m", "labeltool.cli", "--db", url, "ingest", str(root)]


def test_sigkill_during_ingest_never_leaves_partial_videos(tmp_path):
    trials = {f"Suturing_{s}001": 90 for s in "BCDE"}
    root = make_jigsaws(tmp_path / "data", trials)
    url = f"sqlite:///{tmp_path / 'kill.db'}"
    probe_url = f"sqlite:///{tmp_path / 'probe.db'}"
    Store.open(probe_url).close()
    t0 = time.monotonic()
    subprocess.run(_ingest_cmd(probe_url, root.parent), check=True, capture_output=True, timeout=300)
    full_s = time.monotonic() - t0  # kill points are spread over one uninterrupted run
    Store.open(url).close()  # schema first, so kills land in ingest work
    rng = random.Random(7)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    killed_mid_run = 0
    for _ in range(KILLS):
        proc = subprocess.Popen(_ingest_cmd(url, root.parent), env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, 0.9) * full_s)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            killed_mid_run += 1
        proc.wait(60)
        _assert_consistent(url)
        if _count(url, Video) == len(trials):  # finished: start over to kill again
            os.remove(tmp_path / "kill.db")
            Store.open(url).close()
    assert killed_mid_run >= KILLS // 2
    done = subprocess.run(_ingest_cmd(url, root.parent), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert _count(url, Video) == len(trials)
    _assert_consistent(url)


def _count(url, model):
    s = Store.open(url, migrate=False)
    try:
        return s.read(lambda ses: ses.scalar(select(func.count()).select_from(model)))
    finally:
        s.close()


def _assert_consistent(url):
    """Every stored video is complete: all frames, one image each, one kinematics row each."""
    s = Store.open(url, migrate=False)
    try:
        def check(ses):
            for v in ses.scalars(select(Video)):
                frames = ses.scalar(select(func.count()).select_from(Frame).where(Frame.video_id == v.id))
                images = ses.scalar(select(func.count()).select_from(FrameImage).join(Frame).where(Frame.video_id == v.id))
                kin = ses.scalar(select(func.count()).select_from(Kinematics).join(Frame).where(Frame.video_id == v.id))
                assert frames == images == kin == v.frame_count == 45, (v.name, frames, images, kin)
        s.read(check)
    finally:
        s.close()
