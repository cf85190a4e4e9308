"""Decoding a video with OpenCV into the frames labeltool stores.

Resizing (default 640×480) and temporal down-sampling (default 30 → 15 fps) follow the
paper's preprocessing. Down-sampling keeps every ``step``-th source frame, with
``step = round(native_fps / target_fps)`` (at least 1), so stored frame ``i`` is source frame
``i * step`` and its timestamp is ``i * step / native_fps``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from labeltool.ingest.jigsaws import InputError

MAX_PIXELS = 4096 * 4096


@dataclass(frozen=True)
class VideoProbe:
    fps: float
    size_wh: tuple[int, int]
    frame_count: int  # as reported by the container (may be approximate)


def file_sha256(path: Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def _open(path: Path) -> cv2.VideoCapture:
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise InputError(
            f"{path}: not a readable video (OpenCV cannot open it: not a video, a codec it lacks, or a "
            "damaged header); re-export it as MJPG or H.264 (.avi/.mp4), or remove it from the folder"
        )
    return cap


def probe(path: Path) -> VideoProbe:
    path = Path(path)
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the video file is empty (0 bytes); copy it again or remove it from the folder")
    cap = _open(path)
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    if w <= 0 or h <= 0:
        raise InputError(
            f"{path}: the video reports no frame size, so it holds no usable frames; re-export it or "
            "remove it from the folder"
        )
    if w * h > MAX_PIXELS:
        raise InputError(f"{path}: frames of {w}x{h} exceed the {MAX_PIXELS} pixel limit; downscale first")
    if not np.isfinite(fps) or fps <= 0 or fps > 1000:
        raise InputError(f"{path}: the video reports an invalid frame rate ({fps}); re-mux it with a frame rate")
    return VideoProbe(fps=fps, size_wh=(w, h), frame_count=max(n, 0))


def downsample_step(native_fps: float, target_fps: float | None) -> int:
    if not target_fps or target_fps >= native_fps:
        return 1
    return max(1, int(round(native_fps / target_fps)))


def iter_frames(
    path: Path,
    *,
    size_wh: tuple[int, int] | None,
    step: int,
    on_frame: Callable[[], None] | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(source_index, bgr)`` for every ``step``-th frame, resized to ``size_wh``."""
    cap = _open(path)
    try:
        src = 0
        while True:
            if src % step == 0:
                ok, bgr = cap.read()
                if not ok:
                    break
                if size_wh is not None and (bgr.shape[1], bgr.shape[0]) != tuple(size_wh):
                    bgr = cv2.resize(bgr, tuple(size_wh), interpolation=cv2.INTER_AREA)
                yield src, bgr
            elif not cap.grab():
                break
            src += 1
            if on_frame is not None:
                on_frame()
    finally:
        cap.release()
