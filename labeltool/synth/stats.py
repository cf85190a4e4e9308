"""Frame statistics of a video dataset, comparable with those of real JIGSAWS Suturing frames.

The definitions are those of the real-frame reference (aggregate statistics of real
Suturing trials; numbers only): luminance is OpenCV ``BGR2GRAY`` (0-255), saturation the
``S`` channel of OpenCV ``BGR2HSV`` (0-255), hue its ``H`` channel (0-179) over pixels with
``S >= 60``; the grid is the mean luminance of a 4x4 grid of cells (row-major, top-left
first); histograms have 32 equal bins over the channel's range. Per-frame values are
summarised by their median over frames (per bin for histograms).

:func:`frame_stats` is the pure core (one ``(H, W, 3)`` uint8 BGR frame in, a dict out);
:func:`dataset_stats` reads every video of a dataset folder with OpenCV and
:func:`stats_lines` formats the summary next to :data:`REAL_RANGES`.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np

# Medians over real JIGSAWS Suturing frames (two trials), as ranges: what a scene meant to
# look like JIGSAWS must land in (the facts; the 4x4 grid is shown, not tested).
REAL_RANGES: dict[str, tuple[float, float]] = {
    "dark_fraction_lt60": (0.38, 0.42),
    "luminance_std": (64.0, 79.0),
    "low_saturation_fraction_lt40": (0.32, 0.43),
    "bright_fraction_gt180": (0.10, 0.22),
}
SCALARS = ("luminance_mean", "luminance_std", "dark_fraction_lt60", "bright_fraction_gt180",
           "low_saturation_fraction_lt40", "saturated_fraction_ge60")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv")


def frame_stats(frame_bgr: np.ndarray) -> dict[str, float | list[float]]:
    """Statistics of one ``(H, W, 3)`` uint8 BGR frame (see the module docstring)."""
    if frame_bgr.ndim != 3 or frame_bgr.shape[2] != 3 or frame_bgr.dtype != np.uint8:
        raise ValueError(f"frame must be (H, W, 3) uint8 BGR, got {frame_bgr.shape} {frame_bgr.dtype}")
    lum = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY)
    hsv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)
    sat, hue = hsv[..., 1], hsv[..., 0]
    n = float(lum.size)
    h, w = lum.shape
    grid = [float(lum[h * r // 4:h * (r + 1) // 4, w * c // 4:w * (c + 1) // 4].mean()) for r in range(4) for c in range(4)]
    saturated = sat >= 60
    hue_hist = np.bincount((hue[saturated].astype(np.int32) * 32) // 180, minlength=32)[:32].astype(np.float64)
    return {
        "luminance_mean": float(lum.mean()),
        "luminance_std": float(lum.std()),
        "dark_fraction_lt60": float(np.count_nonzero(lum < 60)) / n,
        "bright_fraction_gt180": float(np.count_nonzero(lum > 180)) / n,
        "low_saturation_fraction_lt40": float(np.count_nonzero(sat < 40)) / n,
        "saturated_fraction_ge60": float(np.count_nonzero(saturated)) / n,
        "luminance_grid_4x4": grid,
        "luminance_hist32": (np.bincount(lum.ravel() // 8, minlength=32) / n).tolist(),
        "saturation_hist32": (np.bincount(sat.ravel() // 8, minlength=32) / n).tolist(),
        "hue_hist32_saturated": (hue_hist / max(hue_hist.sum(), 1.0)).tolist(),
    }


def summarise(per_frame: Iterable[dict]) -> dict[str, float | list[float]]:
    """Median over frames of every statistic (per element for lists); adds ``frames``."""
    rows = list(per_frame)
    if not rows:
        raise ValueError("no frames to summarise; is the dataset folder empty?")
    out: dict[str, float | list[float]] = {"frames": float(len(rows))}
    for key in rows[0]:
        values = np.asarray([r[key] for r in rows], dtype=np.float64)
        med = np.median(values, axis=0)
        out[key] = med.tolist() if med.ndim else float(med)
    return out


def video_paths(dataset_dir: Path) -> list[Path]:
    """Every video file under ``dataset_dir`` (a generated dataset or any folder), sorted."""
    root = Path(dataset_dir)
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise FileNotFoundError(f"{root} does not exist; generate a dataset first (labeltool synth OUT)")
    paths = sorted(p for p in root.rglob("*") if p.suffix.lower() in VIDEO_SUFFIXES and p.is_file())
    if not paths:
        raise FileNotFoundError(f"no videos ({', '.join(VIDEO_SUFFIXES)}) under {root}")
    return paths


def dataset_stats(dataset_dir: Path, every: int = 3) -> dict[str, float | list[float]]:
    """Median statistics over every ``every``-th frame of every video under ``dataset_dir``."""
    if every < 1:
        raise ValueError(f"every must be at least 1, got {every}")

    def frames() -> Iterable[dict]:
        for path in video_paths(dataset_dir):
            cap = cv2.VideoCapture(str(path))
            if not cap.isOpened():
                raise OSError(f"OpenCV cannot open {path}; is it a video file?")
            i = 0
            try:
                while True:
                    ok, frame = cap.read()
                    if not ok:
                        break
                    if i % every == 0:
                        yield frame_stats(frame)
                    i += 1
            finally:
                cap.release()

    return summarise(frames())


def within_real_ranges(stats: dict) -> dict[str, bool]:
    """``{statistic: inside its real range}`` for the statistics of :data:`REAL_RANGES`."""
    return {k: lo <= float(stats[k]) <= hi for k, (lo, hi) in REAL_RANGES.items()}


def stats_lines(stats: dict) -> list[str]:
    """A small text table: each statistic, its value and the real JIGSAWS range."""
    lines = [f"frames measured: {int(stats['frames'])}"]
    inside = within_real_ranges(stats)
    for key in SCALARS:
        value = float(stats[key])
        if key in REAL_RANGES:
            lo, hi = REAL_RANGES[key]
            verdict = "inside" if inside[key] else "OUTSIDE"
            lines.append(f"{key:<30} {value:8.3f}   real JIGSAWS {lo:g}-{hi:g}  {verdict}")
        else:
            lines.append(f"{key:<30} {value:8.3f}")
    grid = np.asarray(stats["luminance_grid_4x4"]).reshape(4, 4)
    lines.append("luminance 4x4 grid (top row first):")
    lines.extend("   " + " ".join(f"{v:6.1f}" for v in row) for row in grid)
    return lines
