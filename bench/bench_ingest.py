"""Ingest frames/s against raw OpenCV decode+resize of the same files; random frame reads."""

from __future__ import annotations

import random
import tempfile
import time
from pathlib import Path

import cv2

from bench.common import Row, median, percentile
from labeltool.ingest import ingest_path
from labeltool.store import Store
from labeltool.store.videos import frame_rgb, list_videos


def _raw_decode(paths: list[Path]) -> int:
    """The baseline: decode every frame and resize the kept half, nothing stored."""
    n = 0
    for path in paths:
        cap = cv2.VideoCapture(str(path))
        i = 0
        while True:
            if i % 2 == 0:
                ok, bgr = cap.read()
                if not ok:
                    break
                cv2.resize(bgr, (640, 480), interpolation=cv2.INTER_AREA)
            elif not cap.grab():
                break
            i += 1
            n += 1
        cap.release()
    return n


def run() -> list[Row]:
    from labeltool.synth import generate_dataset

    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        generate_dataset(data, n_videos=2, seed=5, duration_s=6.0)
        videos = sorted((data / "Suturing" / "video").glob("*.avi"))
        raw_fps, ing_fps = [], []
        for rep in range(3):
            t0 = time.perf_counter()
            n = _raw_decode(videos)
            raw_fps.append(n / (time.perf_counter() - t0))
            store = Store.open(f"sqlite:///{tmp}/bench{rep}.db")
            t0 = time.perf_counter()
            summary = ingest_path(store, data)
            ing_fps.append(n / (time.perf_counter() - t0))
            assert summary.ok, summary.failed
        rng = random.Random(0)
        videos_rows = store.read(list_videos)
        frame_ids = store.read(lambda s: [f.id for v in list_videos(s) for f in v.frames])
        lat = []
        for _ in range(300):
            fid = rng.choice(frame_ids)
            t0 = time.perf_counter()
            store.read(lambda s, fid=fid: frame_rgb(s, fid))
            lat.append((time.perf_counter() - t0) * 1000)
        store.close()
    note = f"{len(videos_rows)} videos x 6 s, 30 fps source, one core for OpenCV"
    return [
        Row("ingest", "ingest (decode, resize, JPEG, store)", median(ing_fps), "source frames/s",
            baseline=median(raw_fps), baseline_name="raw OpenCV decode+resize", note=note),
        Row("ingest", "random frame read p50", percentile(lat, 50), "ms", note="SQLite blob + JPEG decode to RGB"),
        Row("ingest", "random frame read p95", percentile(lat, 95), "ms", note="target < 20 ms"),
    ]
