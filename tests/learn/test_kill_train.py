"""SIGKILL `labeltool train` mid-training: no model row, the store unchanged, a rerun registers one.

Kill points are counted in training steps read from the progress bar, not seconds, so every
kill lands in training whatever the machine's speed.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

from labeltool.store.models_registry import list_models
from tests.reliability.snapshots import store_snapshot

STEP = re.compile(r"train learned:\s+\d+%\|[^|]*\|\s*(\d+)/")


def _train_cmd(url: str, steps: int, name: str) -> list[str]:
    return [sys.executable, "-m", "labeltool.cli", "--db", url, "train", "--kind", "learned",
            "--videos", "Suturing_B001", "--steps", str(steps), "--threads", "1", "--name", name]


def _kill_at_step(cmd: list[str], step: int) -> int:
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ})
    seen = [0]

    def read() -> None:
        buf = b""
        while chunk := proc.stderr.read1(4096):
            buf = (buf + chunk)[-4096:]
            found = STEP.findall(buf.decode("utf-8", "replace"))
            if found:
                seen[0] = max(seen[0], int(found[-1]))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 240
    while seen[0] < step and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, f"training ended before step {step} (exit {proc.returncode})"
    proc.send_signal(signal.SIGKILL)
    proc.wait(60)
    reader.join(10)
    return seen[0]


def test_sigkill_during_training_leaves_no_model_and_a_rerun_works(curated_store):
    url = curated_store.url
    before = store_snapshot(curated_store)
    for step in (1, 4, 9):
        reached = _kill_at_step(_train_cmd(url, 5000, "killed"), step)
        assert reached >= step
        assert curated_store.read(list_models) == []
        assert store_snapshot(curated_store) == before
    rerun = subprocess.run(_train_cmd(url, 2, "killed"), capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    [model] = curated_store.read(list_models)
    assert model.name == "killed" and model.params["train_steps_done"] == 2
