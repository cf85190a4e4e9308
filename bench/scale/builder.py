"""The scale store: N JIGSAWS Suturing videos x ~1,800 frames, written through the project's paths.

What a lab's store holds once the whole Suturing set is in and a first annotation round is
done, without rendering every frame (frames and their ground truth come from
:mod:`bench.scale.pool`):

- videos of 900..2,700 stored frames (mean ~1,800: 39 videos hold ~70,000 frames), surgeons
  and skill levels as in JIGSAWS, each frame's JPEG and 76 kinematics values, inserted with
  :func:`labeltool.store.videos.insert_video` (what ``labeltool ingest`` calls);
- a finished ``classical`` run (the real proposer's identity, claims done) with one proposal
  per frame and tool, written with :func:`labeltool.store.labels.apply_proposals` (what the
  propose runner calls): masks are the pool's ground truth dilated, shifted or eroded (tool
  shapes, changing every 40 frames), scores from a per-video difficulty, and the proposers'
  own temporal flags (``iou_prev``, ``tip_jump_px``, ``tool_missing``);
- a sample (:func:`labeltool.sample.run_sample`: 15 of 39 videos, 100 frames each) assigned to
  five residents (:func:`labeltool.sample.assign_videos`), one in five picked videos also
  in lane 1 for agreement;
- the residents' work through :func:`labeltool.store.labels.save_label`: every selected frame
  and a stretch of 10 % of each picked video corrected to the true mask and accepted (tools
  out of view marked absent, 3 % rejected, 10 % of the stretch left corrected), lane 1 on the
  selected frames of its videos;
- depth maps in the depth cache (:func:`labeltool.track3d.service.save_cached`) for every
  frame a person labelled, under the key of a small Depth Anything model folder.

One step is not the project's: the residents' revisions are re-dated afterwards to working
hours over several weeks (one UPDATE of ``revisions.created_at``), since a build takes
minutes, not weeks. On PostgreSQL the build ends with ``ANALYZE``, as autovacuum would.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np

from bench.scale.pool import FramePool
from labeltool.masks import mask_to_rle, rle_iou

# (surgeon, skill, trials) as in JIGSAWS Suturing: 39 trials
SURGEONS = (("B", "N", 5), ("C", "I", 5), ("D", "E", 5), ("E", "E", 5), ("F", "I", 5), ("G", "N", 5),
            ("H", "N", 4), ("I", "N", 5))
RESIDENTS = ("ana", "ben", "cho", "dev", "eli")
PASSWORD = "scale-bench-password"
FRAMES_PER_VIDEO = 100   # sample --frames-per-video
STRETCH = 0.10           # share of each picked video corrected in one contiguous stretch
VARIANT_EVERY = 40       # frames between changes of the proposal's error
START = datetime(2026, 9, 7, 8, 0)  # a Monday: the residents' work is dated from here


def trials(n_videos: int, task: str = "Suturing") -> list[tuple[str, str, str]]:
    """``(name, surgeon, skill)`` of the first ``n_videos`` trials, spread over surgeons first."""
    slots = [(s, k, t) for t in range(1, 6) for s, k, n in SURGEONS if t <= n]
    if not 1 <= n_videos <= len(slots):
        raise ValueError(f"n_videos must be in 1..{len(slots)}, got {n_videos}")
    return [(f"{task}_{s}{t:03d}", s, k) for s, k, t in slots[:n_videos]]


def video_length(i: int) -> int:
    """Stored frames of video ``i`` (1-3 min at 15 fps, ~1,800 on average)."""
    return int(np.random.default_rng(1000 + i).integers(900, 2701))


def pool_walk(pool: FramePool, i: int, n: int) -> np.ndarray:
    """Pool index of each of the ``n`` frames of video ``i``: back and forth through one segment."""
    seg = pool.segments()[i % len(pool.segments())]
    period = 2 * (len(seg) - 1)
    pos = (np.arange(n) + 7 * i) % period
    return seg[np.where(pos < len(seg), pos, period - pos)]


@dataclass
class ScaleSpec:
    """``n_videos`` Suturing trials; ``length_scale`` shortens every video (tests: a small store
    with every kind of row), ``frames_per_video`` is the sample's frames per picked video."""

    n_videos: int
    residents: tuple[str, ...] = RESIDENTS
    length_scale: float = 1.0
    frames_per_video: int = FRAMES_PER_VIDEO

    def length(self, i: int) -> int:
        """Stored frames of video ``i``."""
        return max(2 * self.frames_per_video, round(video_length(i) * self.length_scale))

    @property
    def n_sample(self) -> int:
        return max(2, round(15 * self.n_videos / 39))

    @property
    def n_val(self) -> int:
        return max(1, round(5 * self.n_videos / 39))


@dataclass
class BuildInfo:
    videos: int
    frames: int
    seconds: float
    rows: dict[str, int] = field(default_factory=dict)
    steps_s: dict[str, float] = field(default_factory=dict)


class _Masks:
    """The pool's masks as RLE: ground truth and the proposal variants, encoded once."""

    def __init__(self, pool: FramePool) -> None:
        self.pool = pool
        self._rle: dict[tuple[int, int, int], dict] = {}
        self._iou: dict[tuple, float] = {}

    def rle(self, p: int, tool: int, variant: int) -> dict:
        """Variant 0 dilated 2 px, 1 shifted (3, 2) px, 2 eroded 2 px, 3 the ground truth."""
        key = (p, tool, variant)
        if key not in self._rle:
            import cv2

            m = self.pool.masks[p, tool].astype(np.uint8)
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
            if variant == 0:
                m = cv2.dilate(m, kernel)
            elif variant == 1:
                m = np.roll(np.roll(m, 3, axis=1), 2, axis=0)
                m[:2, :], m[:, :3] = 0, 0
            elif variant == 2:
                m = cv2.erode(m, kernel)
            self._rle[key] = mask_to_rle(m.astype(bool))
        return self._rle[key]

    def iou(self, a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
        if (a, b) not in self._iou:
            self._iou[(a, b)] = rle_iou(self.rle(*a), self.rle(*b))
        return self._iou[(a, b)]


def _new_video(pool: FramePool, i: int, name: str, surgeon: str, skill: str, n: int, *, task: str):
    from labeltool.store.videos import NewFrame, NewVideo

    walk = pool_walk(pool, i, n)
    rng = np.random.default_rng(2000 + i)
    grs = [int(v) for v in rng.integers(1, 6, 6)]
    frames = [NewFrame(index=f, source_index=2 * f, timestamp_s=2 * f / 30.0, jpeg=pool.jpegs[int(p)],
                       kinematics_row=f) for f, p in enumerate(walk)]
    return NewVideo(
        name=name, source_path=f"/scale/{task}/video/{name}_capture1.avi",
        content_hash=hashlib.sha256(f"scale:{name}:{n}".encode()).hexdigest(), native_fps=30.0,
        stored_fps=15.0, native_size_wh=pool.size_wh, size_wh=pool.size_wh, native_frame_count=2 * n,
        frames=frames, task=task, trial=name.rsplit("_", 1)[1], surgeon=surgeon, skill_level=skill,
        grs_total=float(sum(grs)), grs_scores=grs, kinematics=pool.kinematics[walk],
    )


def _proposals(pool: FramePool, masks: _Masks, i: int, frame_ids: list[int]) -> list[tuple[int, Any]]:
    """``(frame_id, LabelRecord)`` of both tools of every frame, as a proposer would give them."""
    from labeltool.record import TOOLS, LabelRecord

    walk = pool_walk(pool, i, len(frame_ids))
    rng = np.random.default_rng(3000 + i)
    difficulty = float(rng.beta(2, 2))
    out = []
    prev: dict[int, tuple[tuple[int, int, int], Any]] = {}
    for f, (fid, p) in enumerate(zip(frame_ids, walk)):
        for k, tool in enumerate(TOOLS):
            key = (int(p), k, (i + f // VARIANT_EVERY) % 3)
            rle = masks.rle(*key)
            missing = not pool.masks[p, k].any()
            tip = None if missing or not pool.visible[p, k] else tuple(float(v) for v in pool.tip_xy[p, k])
            before = prev.get(k)
            flags: dict[str, Any] = {"tool_missing": missing, "iou_prev": None, "tip_jump_px": None}
            if before is not None:
                flags["iou_prev"] = round(masks.iou(before[0], key), 4)
                if tip is not None and before[1] is not None:
                    flags["tip_jump_px"] = round(float(np.hypot(tip[0] - before[1][0], tip[1] - before[1][1])), 2)
            score = 0.0 if missing else round(float(np.clip(0.95 - 0.5 * difficulty + rng.normal(0, 0.05), 0, 1)), 4)
            out.append((fid, LabelRecord(tool=tool, rle=rle, tip_xy=tip, visible=tip is not None, score=score,
                                         source="classical", flags=flags)))
            prev[k] = (key, tip)
    return out


def _videos_and_proposals(store, pool: FramePool, spec: ScaleSpec, masks: _Masks) -> tuple[int, int]:
    """The videos with their frames and one finished classical run's proposals: ``(run id, frames)``."""
    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import open_run
    from labeltool.store import claims, runs
    from labeltool.store.labels import apply_proposals
    from labeltool.store.videos import frame_rows, insert_video

    run_id, _ = open_run(store, build_proposer("classical"))
    total = 0
    video_ids = []
    for i, (name, surgeon, skill) in enumerate(trials(spec.n_videos)):
        new = _new_video(pool, i, name, surgeon, skill, spec.length(i), task="Suturing")

        def write(session, new=new, i=i) -> int:
            video = insert_video(session, new)
            frame_ids = [fid for fid, _index, _src in frame_rows(session, video.id)]
            items = _proposals(pool, masks, i, frame_ids)
            for start in range(0, len(items), 2000):
                apply_proposals(session, items[start:start + 2000], run_id=run_id)
            return video.id

        video_ids.append(store.write(write))
        total += len(new.frames)
    claims.ensure_claims(store, run_id, video_ids)
    worker = claims.worker_name()
    while (claim := claims.claim_next(store, run_id, video_ids, worker)) is not None:
        claims.finish(store, claim.id, worker)
    store.write(lambda s: runs.set_frames_done(s, run_id, total))
    store.write(lambda s: runs.set_run_status(s, run_id, runs.FINISHED))
    return run_id, total


def _sample_and_assign(store, spec: ScaleSpec) -> dict[int, tuple[str, str | None]]:
    """Sample, assign lane 0, and lane 1 for one in five picked videos: ``video_id -> (lane 0, lane 1)``."""
    from labeltool.sample import SampleOptions, assign_videos, reassign_video, run_sample
    from labeltool.store.users import add_user

    def users(session) -> None:
        add_user(session, "lead", "lead", PASSWORD)
        for name in spec.residents:
            add_user(session, name, "resident", PASSWORD)

    store.write(users)
    plan = run_sample(store, SampleOptions(n=spec.n_sample, n_val=spec.n_val, seed=0, batch="scale-build",
                                           frames_per_video=spec.frames_per_video))
    result = store.write(lambda s: assign_videos(s, list(spec.residents)))
    picked = sorted(plan.picked, key=lambda d: d.name)
    owners: dict[int, tuple[str, str | None]] = {}
    for j, d in enumerate(picked):
        first = result.new.get(d.name) or result.kept[d.name]
        second = None
        if j % 5 == 0:
            second = spec.residents[(spec.residents.index(first) + 1) % len(spec.residents)]
            store.write(lambda s, d=d, second=second: reassign_video(s, d.name, second, lane=1))
        owners[d.video_id] = (first, second)
    return owners


def build_store(url: str, spec: ScaleSpec, pool: FramePool, *, depth_model_dir: str) -> BuildInfo:
    """Build the scale store at ``url`` (an empty database) and say what went in."""
    from sqlalchemy import text

    from bench.scale.work import cache_depth, do_the_work, redate
    from labeltool.store import Store

    t0 = time.perf_counter()
    steps: dict[str, float] = {}
    store = Store.open(url)
    masks = _Masks(pool)
    try:
        _run_id, frames = _videos_and_proposals(store, pool, spec, masks)
        steps["videos and proposals"] = time.perf_counter() - t0
        owners = _sample_and_assign(store, spec)
        steps["sample and assign"] = time.perf_counter() - t0 - sum(steps.values())
        work = do_the_work(store, pool, masks, spec, owners, "scale-build")
        redate(store, spec.residents)
        steps["residents' work"] = time.perf_counter() - t0 - sum(steps.values())
        cache_depth(store, pool, depth_model_dir, spec.n_videos)
        steps["depth cache"] = time.perf_counter() - t0 - sum(steps.values())
        if store.dialect == "postgresql":
            with store.engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
                conn.execute(text("ANALYZE"))
        rows = table_rows(store)
        rows["human frames"], rows["human changes"] = work["frames"], work["changes"]
    finally:
        store.close()
    return BuildInfo(videos=spec.n_videos, frames=frames, seconds=time.perf_counter() - t0, rows=rows,
                     steps_s={k: round(v, 1) for k, v in steps.items()})


TABLES = ("videos", "frames", "frame_images", "kinematics", "proposals", "labels", "revisions", "assignments",
          "sampling_decisions", "frame_selections", "depth_cache", "users")


def table_rows(store) -> dict[str, int]:
    from sqlalchemy import text

    with store.engine.connect() as conn:
        return {t: int(conn.execute(text(f"SELECT count(*) FROM {t}")).scalar()) for t in TABLES}
