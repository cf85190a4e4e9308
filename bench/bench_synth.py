"""Synthetic data: rendering frames/s per core for every scene preset, and how the
``jigsaws`` preset's frame statistics compare with real JIGSAWS frames.

- Rendering: two 4-second 640x480 trials per preset rendered in this process on one core
  (OpenCV one thread), frames per CPU second of the process including each trial's set-up
  (textures, clutter, noise), so other jobs on a shared machine do not count; baseline: the
  original ``pad`` look measured the same way. Target >= 15 frames/s per core.
- Statistics: medians over the frames of 24 short ``jigsaws`` trials (seed 21) against the
  real ranges (``labeltool.synth.stats.REAL_RANGES``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.common import Row

SECONDS, TRIALS = 4.0, 2
STATS_SEED, STATS_TRIALS = 21, 24


def _frames_per_cpu_s(root: Path, scene: str) -> float:
    """Frames per CPU second of this process (per core; robust to other jobs on the machine)."""
    from labeltool.synth import generate_dataset

    t0 = time.process_time()
    generate_dataset(root / scene, n_videos=TRIALS, seed=3, duration_s=SECONDS, scene=scene, workers=1)
    return TRIALS * SECONDS * 30 / (time.process_time() - t0)


def run() -> list[Row]:
    import cv2

    from labeltool.synth import REAL_RANGES, SCENES, dataset_stats, generate_dataset

    threads = cv2.getNumThreads()
    rows: list[Row] = []
    try:
        cv2.setNumThreads(1)
        with tempfile.TemporaryDirectory() as tmp:
            speed = {scene: _frames_per_cpu_s(Path(tmp), scene) for scene in ("pad",) + tuple(s for s in SCENES if s != "pad")}
            for scene in SCENES:
                if scene == "pad":
                    continue
                rows.append(Row("synth", f"render {scene}, 640x480, 1 core", speed[scene], "frames/s",
                                baseline=speed["pad"], baseline_name="original pad look",
                                note=f"per CPU second; {TRIALS} x {SECONDS:g} s trials incl. set-up; target >= 15"))
            stats_dir = Path(tmp) / "stats"
            generate_dataset(stats_dir, n_videos=STATS_TRIALS, seed=STATS_SEED, duration_s=0.1, scene="jigsaws")
            st = dataset_stats(stats_dir, every=1)
    finally:
        cv2.setNumThreads(threads)
    for key, (lo, hi) in REAL_RANGES.items():
        inside = "inside" if lo <= st[key] <= hi else "OUTSIDE"
        rows.append(Row("synth", f"jigsaws {key} (median)", float(st[key]), "",
                        note=f"real JIGSAWS {lo:g}-{hi:g}: {inside}"))
    return rows
