"""Proposers: classical frames/s into the store vs raw JPEG decode; florence-sam2 s/frame.

- ``classical`` end to end (read JPEG from the store, decode, propose, commit both tools'
  labels per frame) on one core (OpenCV and torch set to one thread), against the same
  frames only decoded from the store, in the same process.
- ``florence-sam2`` seconds per frame with the full-size architectures of
  Florence-2-base and SAM 2.1 hiera-tiny and random weights (compute does not depend on
  weight values), CPU; on a GPU too when one is visible. Florence-2 generates a fixed 20
  tokens with 3 beams (about what two boxes take). SAM 2 video mode (track a frame from
  memory) against image mode (encode + decode both tools) per frame.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import Row, median

N_VIDEOS, DURATION_S = 2, 4.0


def _store_with_frames(tmp: Path):
    from labeltool.ingest import ingest_path
    from labeltool.store import Store
    from labeltool.synth import generate_dataset

    data = tmp / "data"
    generate_dataset(data, n_videos=N_VIDEOS, seed=5, duration_s=DURATION_S)
    store = Store.open(f"sqlite:///{tmp}/bench.db")
    assert ingest_path(store, data).ok
    return store


def _decode_all(store) -> int:
    from sqlalchemy import select

    from labeltool.store.models import FrameImage
    from labeltool.store.videos import decode_jpeg_rgb

    ids = store.read(lambda s: list(s.scalars(select(FrameImage.frame_id).order_by(FrameImage.frame_id))))
    for start in range(0, len(ids), 16):
        chunk = ids[start:start + 16]
        blobs = store.read(lambda s, chunk=chunk: list(s.scalars(
            select(FrameImage.jpeg).where(FrameImage.frame_id.in_(chunk)))))
        for b in blobs:
            decode_jpeg_rgb(b)
    return len(ids)


def _classical_rows(tmp: Path) -> list[Row]:
    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer

    store = _store_with_frames(tmp)
    decode_fps, propose_fps = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        n = _decode_all(store)
        decode_fps.append(n / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        summary = run_proposer(store, build_proposer("classical"), new_run=True)
        propose_fps.append(summary.frames_done / (time.perf_counter() - t0))
    store.close()
    return [
        Row("propose", "classical end to end into the store (1 core)", median(propose_fps), "frames/s",
            baseline=median(decode_fps), baseline_name="JPEG read + decode only",
            note=f"{n} frames 640x480 (jigsaws look), 2 labels/frame, background model included; version 1 ran 64"),
    ]


def _foundation_rows(tmp: Path, device: str) -> list[Row]:
    import torch

    from labeltool.propose.florence import FlorenceDetector
    from labeltool.propose.hub import model_entry
    from labeltool.propose.sam2_backend import Sam2Segmenter, Sam2VideoTracker
    from labeltool.propose.tiny import save_florence, save_sam2

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (480, 640, 3), dtype=np.uint8) for _ in range(3)]
    half = device == "cuda"
    fdtype = torch.float16 if half else torch.float32
    sdtype = torch.bfloat16 if half else torch.float32
    fl_model, fl_proc = save_florence(tmp / "florence", size="base", save_model=False)
    detector = FlorenceDetector(fl_model.to(device, fdtype).eval(), fl_proc, device=device, dtype=fdtype,
                                entry=model_entry(tmp / "florence"), num_beams=3, max_new_tokens=20)
    detector.model.generation_config.min_new_tokens = 20  # random weights: a fixed answer length
    sam_model, sam_proc = save_sam2(tmp / "sam2", size="hiera-tiny", save_model=False)
    from transformers import Sam2Model, Sam2Processor

    image_model = Sam2Model(sam_model.config).to(device, sdtype).eval()
    image_model.load_state_dict(sam_model.state_dict(), strict=False)
    segmenter = Sam2Segmenter(image_model, Sam2Processor.from_pretrained(tmp / "sam2"), device=device, dtype=sdtype,
                              model_id=str(tmp / "sam2"), entry={})
    tracker = Sam2VideoTracker(sam_model.to(device, sdtype).eval(), sam_proc, device=device, dtype=sdtype)

    def sync() -> None:
        if device == "cuda":
            torch.cuda.synchronize()

    def timed(fn, reps: int) -> float:
        fn()
        sync()
        out = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            sync()
            out.append(time.perf_counter() - t0)
        return median(out)

    reps = 2 if device == "cpu" else 10
    boxes = [(0.0, 0.0, 250.0, 200.0), (390.0, 0.0, 640.0, 230.0)]
    t_florence = timed(lambda: detector.detect(frames[:1], "surgical tools"), reps)

    def sam_image() -> None:
        segmenter.set_image(frames[1])
        for b in boxes:
            segmenter.predict(box_xyxy=b)

    t_sam = timed(sam_image, reps)
    tracker.start(frames[0], boxes={1: boxes[0], 2: boxes[1]})
    t_track = timed(lambda: tracker.track(frames[2]), reps)
    where = "GPU" if device == "cuda" else f"CPU, {torch.get_num_threads()} threads"
    note = "full-size architectures, random weights"
    return [
        Row("propose", f"florence-sam2 per frame, {where}", (t_florence + t_sam) * 1e3, "ms",
            note=f"{note}; paper: 58.5 ms on an A100"),
        Row("propose", f"Florence-2-base boxes, {where}", t_florence * 1e3, "ms", note="20 tokens, 3 beams; paper 34.4 ms"),
        Row("propose", f"SAM 2.1 hiera-tiny image mode, 2 boxes, {where}", t_sam * 1e3, "ms", note="paper 24.1 ms"),
        Row("propose", f"SAM 2.1 hiera-tiny video mode (track 2 objects), {where}", t_track * 1e3, "ms",
            baseline=t_sam * 1e3, baseline_name="image mode"),
    ]


def run() -> list[Row]:
    import cv2
    import torch

    threads, cv_threads = torch.get_num_threads(), cv2.getNumThreads()
    rows: list[Row] = []
    try:
        cv2.setNumThreads(1)
        torch.set_num_threads(1)
        with tempfile.TemporaryDirectory() as tmp:
            rows += _classical_rows(Path(tmp))
        torch.set_num_threads(threads)  # the foundation models get every core
        with tempfile.TemporaryDirectory() as tmp:
            rows += _foundation_rows(Path(tmp), "cpu")
        if torch.cuda.is_available():
            with tempfile.TemporaryDirectory() as tmp:
                rows += _foundation_rows(Path(tmp), "cuda")
    finally:
        torch.set_num_threads(threads)
        cv2.setNumThreads(cv_threads)
    return rows
