"""SIGKILL `labeltool export` at random points, 20 times: OUT is never half-written."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.db import copy_db

KILLS = 20


def _complete_or_absent(out: Path) -> bool:
    """OUT is absent, or a whole export: every file the manifest counts is there."""
    if not out.exists():
        return False
    manifest = json.loads((out / "manifest.json").read_text())
    files = [p for p in out.rglob("*") if p.is_file() and p.name != "manifest.json"]
    assert manifest["labeltool_export"] is True
    assert len(files) == manifest["files"]["total"], (len(files), manifest["files"])
    return True


def test_sigkill_during_export(accepted_db, tmp_path):
    db = copy_db(accepted_db, tmp_path / "store.db")
    out = tmp_path / "exports" / "yolo"
    cmd = [sys.executable, "-m", "labeltool.cli", "--db", f"sqlite:///{db}", "export", "yolo", str(out), "--overwrite"]
    t0 = time.monotonic()
    subprocess.run([*cmd[:-2], str(tmp_path / "probe")], check=True, capture_output=True, timeout=300)
    full_s = time.monotonic() - t0  # kill points are spread over one uninterrupted run
    rng = random.Random(3)
    killed = completed = 0
    for _ in range(KILLS):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, 0.9) * full_s)
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            killed += 1
        proc.wait(120)
        completed += _complete_or_absent(out)
    assert killed >= KILLS // 2, (killed, completed)
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert _complete_or_absent(out)
    leftovers = [p.name for p in out.parent.iterdir() if p.name != "yolo"]
    assert leftovers == [], leftovers  # stale temporary folders of killed runs were cleaned up
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0
    assert os.listdir(out.parent) == ["yolo"]
