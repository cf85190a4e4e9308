"""`make demo`'s main job runs end to end on the embedded defaults (UI start excluded)."""

import subprocess
import sys

from sqlalchemy import func, select

from labeltool.store import Store
from labeltool.store.models import Assignment, Label, SamplingDecision, Video


def test_demo_pipeline_runs_and_is_idempotent(tmp_path):
    cmd = [sys.executable, "-m", "labeltool.demo", "--dir", str(tmp_path / "demo"), "--videos", "3", "--no-serve"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    assert "password for all" in first.stdout
    store = Store.open(f"sqlite:///{tmp_path / 'demo' / 'labeltool.db'}")
    count = lambda model: store.read(lambda s: s.scalar(select(func.count()).select_from(model)))  # noqa: E731
    videos, labels = count(Video), count(Label)
    assert videos == 3 and labels == 2 * store.read(lambda s: s.scalar(select(func.sum(Video.frame_count))))
    assert count(SamplingDecision) == 3 and count(Assignment) >= 1
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert second.returncode == 0, second.stderr[-3000:]
    assert "already present 3" in second.stdout
    assert (count(Video), count(Label), count(SamplingDecision)) == (videos, labels, 3)
    store.close()
