"""A pool of real synthetic frames to reuse: rendered once, then every stored frame points at one.

:data:`POOL_VIDEOS` synthetic Suturing videos (scene ``jigsaws``, the default look, each drawn
with its own lighting, pad and clutter) of :data:`POOL_SECONDS` seconds are rendered with
:func:`labeltool.synth.generate_dataset` and decoded the way ingest decodes (every second
source frame, 640x480); each is one *segment* of consecutive frames. For each kept frame the pool holds what a real
store would hold or what its labels are made from: the JPEG bytes exactly as ingest stores
them, the ground-truth tool masks (tool shapes: shaft, wrist, jaws), tips and visibility, the
frame's 76 kinematics values, and its depth (inverse camera depth, as a relative depth model
gives it) encoded as the depth cache stores it. The pool is cached under the bench cache
folder; its key changes with this file.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

POOL_VIDEOS = 6
POOL_SECONDS = 3.0
POOL_SEED = 17
REPO = Path(__file__).resolve().parents[2]


def cache_root() -> Path:
    """``BENCH_CACHE`` or ``bench/cache/`` in the checkout (git ignores it)."""
    root = Path(os.environ.get("BENCH_CACHE") or REPO / "bench" / "cache")
    root.mkdir(parents=True, exist_ok=True)
    return root


def source_key(*paths: Path) -> str:
    """A short hash of these files' bytes (the cache key of what they build)."""
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(str(path.relative_to(REPO)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


@dataclass
class FramePool:
    """``P`` stored frames and what labels are made of; index ``p`` in ``0..P-1``."""

    jpegs: list[bytes]          # as ingest stores them (images.STORED_JPEG_QUALITY, q90)
    masks: np.ndarray           # (P, 2, H, W) bool, tool 0 left, 1 right
    tip_xy: np.ndarray          # (P, 2, 2) px
    visible: np.ndarray         # (P, 2) bool
    kinematics: np.ndarray      # (P, 76) float64, the row of each frame's source frame
    depth_f16: np.ndarray       # (P, H/2, W/2) float16, what the depth cache holds
    segment: np.ndarray         # (P,) which rendered video each frame comes from
    size_wh: tuple[int, int]

    @property
    def n(self) -> int:
        return len(self.jpegs)

    def segments(self) -> list[np.ndarray]:
        """The pool indices of each segment, in frame order."""
        return [np.flatnonzero(self.segment == k) for k in range(int(self.segment.max()) + 1)]

    def bgr(self, p: int) -> np.ndarray:
        import cv2

        return cv2.imdecode(np.frombuffer(self.jpegs[p], np.uint8), cv2.IMREAD_COLOR)


def render_pool(work: Path, *, n_videos: int = POOL_VIDEOS, seconds: float = POOL_SECONDS) -> FramePool:
    """Render ``n_videos`` synthetic videos of ``seconds`` into ``work`` and read the pool from them."""
    from labeltool.images import bgr_to_jpeg
    from labeltool.ingest.jigsaws import load_kinematics
    from labeltool.ingest.video import iter_frames
    from labeltool.synth import generate_dataset, load_ground_truth
    from labeltool.track3d.depth.cache import encode_map

    generate_dataset(work, n_videos=n_videos, seed=POOL_SEED, duration_s=seconds, scene="jigsaws")
    jpegs, masks, tips, visible, rows, depth, segment = [], [], [], [], [], [], []
    for k, video in enumerate(sorted((work / "Suturing" / "video").glob("*.avi"))):
        trial = video.stem.removesuffix("_capture1")
        gt = load_ground_truth(work, trial)
        kin = load_kinematics(work / "Suturing" / "kinematics" / "AllGestures" / f"{trial}.txt")
        for src, bgr in iter_frames(video, size_wh=(640, 480), step=2):
            if src >= gt.n_frames or src >= kin.shape[0]:
                break
            jpegs.append(bgr_to_jpeg(bgr))
            masks.append(np.stack([gt.mask(src, 0), gt.mask(src, 1)]))
            tips.append(gt.tip_xy[src])
            visible.append(gt.visible[src])
            rows.append(kin[src])
            z = gt.depth(src)
            inverse = np.where(np.isfinite(z) & (z > 0), 1.0 / np.maximum(z, 1e-3), 0.0).astype(np.float32)
            h, w, blob = encode_map(inverse, 0.5)
            depth.append(np.frombuffer(blob, np.float16).reshape(h, w))
            segment.append(k)
    return FramePool(jpegs=jpegs, masks=np.array(masks), tip_xy=np.array(tips, np.float64),
                     visible=np.array(visible, bool), kinematics=np.array(rows), depth_f16=np.array(depth),
                     segment=np.array(segment), size_wh=gt.size_wh)


def _save(pool: FramePool, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / "pool.npz", masks=np.packbits(pool.masks, axis=-1), tip_xy=pool.tip_xy,
                        visible=pool.visible, kinematics=pool.kinematics, depth_f16=pool.depth_f16,
                        segment=pool.segment)
    for p, jpeg in enumerate(pool.jpegs):
        (folder / f"{p:04d}.jpg").write_bytes(jpeg)
    (folder / "pool.json").write_text(json.dumps({"n": pool.n, "size_wh": list(pool.size_wh)}))


def _load(folder: Path) -> FramePool:
    meta = json.loads((folder / "pool.json").read_text())
    w, h = meta["size_wh"]
    arrays = np.load(folder / "pool.npz")
    masks = np.unpackbits(arrays["masks"], axis=-1, count=w).astype(bool)
    jpegs = [(folder / f"{p:04d}.jpg").read_bytes() for p in range(meta["n"])]
    return FramePool(jpegs=jpegs, masks=masks, tip_xy=arrays["tip_xy"], visible=arrays["visible"],
                     kinematics=arrays["kinematics"], depth_f16=arrays["depth_f16"], segment=arrays["segment"],
                     size_wh=(w, h))


def load_pool() -> FramePool:
    """The frame pool, rendered on first use (~40 s) and read from the cache afterwards."""
    folder = cache_root() / f"pool-{source_key(Path(__file__))}"
    if not (folder / "pool.json").is_file():
        work = folder.with_name(folder.name + ".render")
        shutil.rmtree(work, ignore_errors=True)
        pool = render_pool(work)
        tmp = folder.with_name(folder.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        _save(pool, tmp)
        os.replace(tmp, folder)
        shutil.rmtree(work, ignore_errors=True)
    return _load(folder)
