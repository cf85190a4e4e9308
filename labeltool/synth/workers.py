"""Render trials in parallel worker processes (``python -m labeltool.synth.workers``).

Rendering is numpy/OpenCV work with a lot of small array calls, so threads share one core
poorly. Each worker is a fresh interpreter started with ``subprocess`` (not
``multiprocessing``), so the caller's ``__main__`` is never re-imported and scripts need
no ``if __name__ == "__main__"`` guard. A worker renders its share of the trials and
reports on stdout, one JSON object per line: ``{"frame": 1}`` after every frame and
``{"trial": ..., "line": ...}`` (the meta-file line) after every trial.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

import labeltool


def run_in_subprocesses(jobs: list[dict], n_workers: int, on_frame: Callable[[], None] | None = None) -> list[str]:
    """Run :func:`labeltool.synth.dataset.generate_trial` for each job in ``n_workers`` processes.

    Args:
        jobs: keyword arguments of ``generate_trial`` (JSON-serialisable), one dict per trial.
        n_workers: number of processes; job ``i`` goes to worker ``i % n_workers``.
        on_frame: called (from reader threads, one call at a time) after each rendered frame.

    Returns:
        The meta-file lines, in job order.

    Raises:
        RuntimeError: a worker failed; the message carries the end of its stderr.
    """
    shares = [jobs[k::n_workers] for k in range(n_workers)]
    env = dict(os.environ)
    root = str(Path(labeltool.__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("OMP_NUM_THREADS", "1")
    shares = [share for share in shares if share]
    logs = [tempfile.TemporaryFile(mode="w+") for _ in shares]  # a file, so stderr never blocks
    procs = [
        subprocess.Popen([sys.executable, "-m", "labeltool.synth.workers"], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=log, text=True, env=env)
        for log in logs
    ]
    lines: dict[str, str] = {}
    lock = threading.Lock()
    errors: list[str] = []

    def pump(proc: subprocess.Popen, share: list[dict], log) -> None:
        proc.stdin.write(json.dumps(share))
        proc.stdin.close()
        for raw in proc.stdout:
            try:
                msg = json.loads(raw)
            except ValueError:
                continue  # something else printed to stdout; not ours
            if not isinstance(msg, dict):
                continue
            with lock:
                if "frame" in msg and on_frame is not None:
                    on_frame()
                elif "trial" in msg:
                    lines[msg["trial"]] = msg["line"]
        if proc.wait() != 0:
            log.seek(0)
            with lock:
                errors.append(log.read().strip()[-2000:] or f"exit status {proc.returncode}")

    readers = [threading.Thread(target=pump, args=args, daemon=True) for args in zip(procs, shares, logs)]
    try:
        for t in readers:
            t.start()
        for t in readers:
            t.join()
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in logs:
            log.close()
    if errors:
        raise RuntimeError("a synthetic-data worker process failed:\n" + "\n---\n".join(errors))
    names = [f"{job['task']}_{job['surgeon']}{job['number']:03d}" for job in jobs]
    missing = [name for name in names if name not in lines]
    if missing:
        raise RuntimeError(f"synthetic-data workers exited without reporting {missing}")
    return [lines[name] for name in names]


def _main() -> None:
    import cv2

    from labeltool.synth.dataset import generate_trial

    cv2.setNumThreads(1)  # one process per core already
    for job in json.loads(sys.stdin.read()):
        job = dict(job, size_wh=tuple(job["size_wh"]))
        name = f"{job['task']}_{job['surgeon']}{job['number']:03d}"
        line = generate_trial(**job, on_frame=lambda: print('{"frame": 1}', flush=True))
        print(json.dumps({"trial": name, "line": line}), flush=True)


if __name__ == "__main__":
    _main()
