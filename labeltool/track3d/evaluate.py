"""``labeltool evaluate``: 2D tips from the store + depth → 3D tracks scored against kinematics.

:func:`evaluate` wires the parts: select videos (:mod:`.data`), read each label source's
tips (:mod:`.sources`), read depth at every predicted tip once for all sources (depth maps
from the cache, computed where missing: :mod:`.depth.cache`), then fit and score each
source (:mod:`.score`). Writing the report is :func:`labeltool.track3d.report.save_report`.
Frames flagged *difficult* in lane 0 (:mod:`labeltool.curate.flags`) are left out of every source's
fit and scores unless ``include_difficult`` (``--include-difficult``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from labeltool.record import DIFFICULT
from labeltool.store import Store
from labeltool.store.labels import flagged_frame_ids
from labeltool.track3d.camera import CAMERA_MODES
from labeltool.track3d.data import VideoData, load_videos
from labeltool.track3d.depth import build_depth
from labeltool.track3d.depth.base import FrameRef
from labeltool.track3d.depth.cache import iter_depth_maps
from labeltool.track3d.depth.gt import GroundTruthSet, GtTipDepth
from labeltool.track3d.errors import EvaluationError
from labeltool.track3d.metrics import SCALINGS
from labeltool.track3d.score import FIT_SCOPES, ScoreOptions, SourceScore, check_fit_frames, score_source
from labeltool.track3d.sources import LabelSource, Tips, load_tips, parse_source
from labeltool.track3d.tipdepth import TIP_DEPTH_RULES, depth_at_tip


@dataclass
class EvalOptions:
    labels: list[str] = field(default_factory=lambda: ["accepted"])
    depth: str = "depth-anything"
    depth_model: str | None = None
    camera: str = "paper"
    fit_frames: int = 1000
    fit_scope: str = "dataset"
    seed: int = 0
    scaling: str = "none"
    tip_depth: str = "mask-nearest"
    gt_dir: Path | None = None
    intrinsics: str | None = None
    videos: list[str] | None = None
    split: str | None = None
    recompute_depth: bool = False
    device: str | None = None
    batch_size: int | None = None
    include_difficult: bool = False  # frames flagged difficult are left out of every score by default
    progress: bool = False

    def to_json(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["gt_dir"] = str(self.gt_dir) if self.gt_dir else None
        d.pop("progress")
        return d


@dataclass
class SourceResult:
    source: LabelSource
    tips: list[Tips]
    depths: list[np.ndarray]   # (T, 2) per video, nan where no tip
    score: SourceScore


@dataclass
class Evaluation:
    options: EvalOptions
    videos: list[VideoData]
    results: list[SourceResult]
    depth_info: dict[str, Any]
    timing_s: dict[str, float]
    difficult_left_out: int = 0  # frames flagged difficult that no score used


def _check(opts: EvalOptions) -> None:
    for name, value, allowed in (
        ("--camera", opts.camera, CAMERA_MODES), ("--fit-scope", opts.fit_scope, FIT_SCOPES),
        ("--scaling", opts.scaling, SCALINGS), ("--tip-depth", opts.tip_depth, TIP_DEPTH_RULES),
    ):
        if value not in allowed:
            raise EvaluationError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")
    if not opts.labels:
        raise EvaluationError("give at least one --labels source (accepted, run:ID or gt)")
    if opts.scaling == "median" and opts.camera == "paper" and not opts.gt_dir:
        raise EvaluationError(
            "--scaling median scales about the camera centre, which paper mode does not know; "
            "use --camera pinhole or --gt-dir"
        )


def evaluate(store: Store, opts: EvalOptions) -> Evaluation:
    """Run the whole evaluation; raises :class:`EvaluationError` on bad input."""
    _check(opts)
    t0 = time.perf_counter()
    gt = GroundTruthSet(opts.gt_dir) if opts.gt_dir else None
    videos = load_videos(store, names=opts.videos, split=opts.split, gt=gt, intrinsics_text=opts.intrinsics)
    sources = [parse_source(s, store, has_gt=gt is not None) for s in opts.labels]
    if opts.camera == "pinhole":
        missing = [v.name for v in videos if v.intrinsics is None]
        if missing:
            raise EvaluationError(
                f"pinhole mode needs intrinsics, and {', '.join(missing[:5])}"
                f"{' and others' if len(missing) > 5 else ''} has none: pass --intrinsics fx,fy,cx,cy "
                "(stored-frame pixels), set Video.camera, or use --camera paper"
            )
    backend = build_depth(opts.depth, model=opts.depth_model, gt_dir=opts.gt_dir, device=opts.device,
                          batch_size=opts.batch_size)
    if opts.camera == "pinhole" and not backend.metric:
        raise EvaluationError(
            f"pinhole mode back-projects with metric depth, but {opts.depth} ({backend.description}) "
            "is relative; use --camera paper or a metric model (Depth-Anything-V2-Metric-*, metric3d)"
        )
    sopts = ScoreOptions(camera=opts.camera, fit_frames=opts.fit_frames, fit_scope=opts.fit_scope,
                         seed=opts.seed, scaling=opts.scaling, metric_depth=bool(backend.metric))
    difficult = set() if opts.include_difficult else store.read(
        lambda s: flagged_frame_ids(s, DIFFICULT, video_ids=[v.video_id for v in videos]))
    tips = []
    for src in sources:
        bar = tqdm(videos, desc=f"tips {src.spec}", unit="video", disable=not opts.progress, leave=False)
        tips.append([load_tips(store, src, v, gt).leave_out(np.isin(v.frame_id, sorted(difficult))) for v in bar])
        try:
            check_fit_frames(videos, tips[-1], sopts)
        except EvaluationError as exc:
            raise EvaluationError(f"--labels {src.spec}: {exc}") from None
    t1 = time.perf_counter()
    depths, info = _tip_depths(store, backend, videos, tips, opts)
    t2 = time.perf_counter()
    results = []
    for src, src_tips, src_depths in zip(sources, tips, depths):
        score = score_source(videos, src_tips, src_depths, sopts)
        results.append(SourceResult(source=src, tips=src_tips, depths=src_depths, score=score))
    t3 = time.perf_counter()
    timing = {"load_s": t1 - t0, "depth_s": t2 - t1, "score_s": t3 - t2, "total_s": t3 - t0}
    left_out = sum(int(np.isin(v.frame_id, sorted(difficult)).sum()) for v in videos)
    return Evaluation(options=opts, videos=videos, results=results, depth_info=info, timing_s=timing,
                      difficult_left_out=left_out)


def _tip_depths(
    store: Store, backend, videos: list[VideoData], tips: list[list[Tips]], opts: EvalOptions
) -> tuple[list[list[np.ndarray]], dict[str, Any]]:
    """Depth at every predicted tip of every source: ``[source][video] -> (T, 2)``."""
    out = [[np.full((v.n_frames, 2), np.nan) for v in videos] for _ in tips]
    info: dict[str, Any] = {"backend": opts.depth, "cache_key": backend.cache_key,
                            "metric": bool(backend.metric), "description": backend.description}
    if isinstance(backend, GtTipDepth):
        for s, per_video in enumerate(tips):
            for i, (v, tp) in enumerate(zip(videos, per_video)):
                t_idx, k_idx = np.nonzero(tp.visible)
                out[s][i][t_idx, k_idx] = backend.tip_depth(v.name, v.source_index[t_idx], k_idx)
        info.update(frames=0, cached=0, computed=0)
        return out, info
    frames: list[FrameRef] = []
    where: dict[int, tuple[int, int]] = {}
    for i, v in enumerate(videos):
        needed = np.zeros(v.n_frames, bool)
        for per_video in tips:
            needed |= per_video[i].visible.any(axis=1)
        for t in np.flatnonzero(needed):
            frames.append(FrameRef(frame_id=int(v.frame_id[t]), video=v.name, index=int(v.index[t]),
                                   source_index=int(v.source_index[t]), size_wh=v.size_wh, intrinsics=v.intrinsics))
            where[int(v.frame_id[t])] = (i, int(t))
    stats: dict[str, int] = {}
    maps = iter_depth_maps(store, backend, frames, recompute=opts.recompute_depth, progress=opts.progress, stats=stats)
    for frame, depth in maps:
        i, t = where[frame.frame_id]
        for s, per_video in enumerate(tips):
            tp = per_video[i]
            for k in np.flatnonzero(tp.visible[t]):
                mask = tp.mask(t, int(k)) if opts.tip_depth == "mask-nearest" else None
                if mask is not None and mask.shape != depth.shape:
                    mask = None  # a label of another size cannot guide the read; use the tip pixel
                out[s][i][t, k] = depth_at_tip(depth, tuple(tp.tip_xy[t, k]), mask, rule=opts.tip_depth)
    info.update(frames=len(frames), **stats)
    return out, info
