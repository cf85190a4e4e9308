"""Depth maps through the store's ``depth_cache`` table: computed once per (frame, backend).

Maps are stored (:mod:`labeltool.track3d.service`) as float16, row-major, at ``backend.cache_scale`` of the frame size
(model backends: half size, 320x240 for 640x480 frames, 154 KB a frame) and resized back
(bilinear) when read. A backend with ``cacheable = False`` (the synthetic ground truth) is
recomputed instead. :func:`iter_depth_maps` yields maps frame by frame, so memory stays
flat however many frames are evaluated; each chunk of new maps is written in its own short
transaction.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from tqdm import tqdm

from labeltool.store import Store
from labeltool.store.videos import frame_rgb
from labeltool.track3d import service
from labeltool.track3d.depth.base import DepthBackend, FrameRef

CHUNK_FRAMES = 32


def encode_map(depth_hw: np.ndarray, scale: float) -> tuple[int, int, bytes]:
    """``(height, width, float16 bytes)`` of a map resized by ``scale``."""
    import cv2

    d = np.asarray(depth_hw, dtype=np.float32)
    if scale != 1.0:
        h, w = d.shape
        size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
        d = cv2.resize(d, size, interpolation=cv2.INTER_AREA)
    f16 = np.clip(d, -65504, 65504).astype(np.float16)
    return f16.shape[0], f16.shape[1], f16.tobytes()


def decode_map(height: int, width: int, blob: bytes, size_wh: tuple[int, int]) -> np.ndarray:
    """float16 bytes → ``(H, W)`` float32 at ``size_wh``."""
    import cv2

    d = np.frombuffer(blob, dtype=np.float16).reshape(height, width).astype(np.float32)
    if (width, height) != tuple(size_wh):
        d = cv2.resize(d, tuple(size_wh), interpolation=cv2.INTER_LINEAR)
    return d


def iter_depth_maps(
    store: Store, backend: DepthBackend, frames: list[FrameRef], *, recompute: bool = False,
    progress: bool = False, stats: dict[str, int] | None = None,
) -> Iterator[tuple[FrameRef, np.ndarray]]:
    """Yield ``(frame, depth (H, W) float32)`` for every frame, computing only what is missing.

    ``stats`` (if given) is updated with the ``cached`` and ``computed`` frame counts.
    """
    bar = tqdm(total=len(frames), desc=f"depth {backend.name}", unit="frame", disable=not progress)
    stats = stats if stats is not None else {}
    stats.setdefault("cached", 0)
    stats.setdefault("computed", 0)
    try:
        for start in range(0, len(frames), CHUNK_FRAMES):
            chunk = frames[start:start + CHUNK_FRAMES]
            cached = {} if (recompute or not backend.cacheable) else store.read(
                lambda s, ids=[f.frame_id for f in chunk]: service.load_cached(s, ids, backend.cache_key)
            )
            missing = [f for f in chunk if f.frame_id not in cached]
            fresh: dict[int, np.ndarray] = {}
            for b in range(0, len(missing), backend.batch_size):
                batch = missing[b:b + backend.batch_size]
                rgbs = (
                    store.read(lambda s, batch=batch: [frame_rgb(s, f.frame_id) for f in batch])
                    if backend.needs_rgb else [None] * len(batch)
                )
                for f, depth in zip(batch, backend.predict(batch, rgbs)):
                    fresh[f.frame_id] = depth
                bar.update(len(batch))
            if fresh and backend.cacheable:
                encoded = [(fid, encode_map(d, backend.cache_scale)) for fid, d in fresh.items()]
                store.write(lambda s, encoded=encoded: service.save_cached(s, backend.cache_key, encoded))
                # Read back through the same encoding, so a first and a cached run agree exactly.
                fresh = {fid: decode_map(h, w, blob, _size(chunk, fid)) for fid, (h, w, blob) in encoded}
            stats["computed"] += len(fresh)
            stats["cached"] += len(chunk) - len(missing)
            bar.update(len(chunk) - len(missing))
            bar.set_postfix(stats)
            for f in chunk:
                if f.frame_id in fresh:
                    depth = fresh[f.frame_id]
                else:
                    h, w, blob = cached[f.frame_id]
                    depth = decode_map(h, w, blob, f.size_wh)
                scale = backend.postscale(f)
                yield f, depth * np.float32(scale) if scale != 1.0 else depth
    finally:
        bar.close()


def _size(chunk: list[FrameRef], frame_id: int) -> tuple[int, int]:
    return next(f.size_wh for f in chunk if f.frame_id == frame_id)
