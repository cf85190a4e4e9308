"""Scoring one label source: camera coordinates → per-tool fit → world tips → metrics.

Pure numpy over the arrays the evaluation assembled (:class:`VideoData`, :class:`Tips`
and tip depths per video); nothing here reads the store or files.

Fit frames: per tool, ``fit_frames`` frames are drawn with the seed from the frames where
that tool has a predicted tip, a finite depth and a kinematics row, over the whole dataset
(``fit_scope="dataset"``, as the paper: one ``R|t`` per tool) or within each video
(``fit_scope="video"``: one per tool and video, for datasets whose camera moves between
videos). Everything else the source covers is scored; fit frames never are.

Threshold depth ``z`` of the TAPVid-3D radii (first that applies): the synthetic
ground-truth camera depth of the tip (``--gt-dir``); otherwise the kinematics point mapped
back into camera coordinates by the inverse of the tool's fit, whose ``z`` is metric in
``pinhole`` mode and in ``paper`` mode with a metric depth backend. With a relative backend
in ``paper`` mode and no ground truth, or without intrinsics, AJ/APD are not computed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from labeltool.record import TOOLS
from labeltool.track3d.camera import camera_xyz
from labeltool.track3d.data import VideoData
from labeltool.track3d.errors import EvaluationError
from labeltool.track3d.fit import MIN_FIT_POINTS, AffineFit, FitError, fit_affine, sample_fit_indices
from labeltool.track3d.metrics import (
    intrinsics_for_short_side,
    mean_over_videos,
    regression_errors,
    tapvid3d_metrics,
)
from labeltool.track3d.sources import Tips

FIT_SCOPES: tuple[str, ...] = ("dataset", "video")


@dataclass
class ScoreOptions:
    camera: str = "paper"
    fit_frames: int = 1000
    fit_scope: str = "dataset"
    seed: int = 0
    scaling: str = "none"
    metric_depth: bool = False  # the depth backend returns metres


@dataclass
class VideoScore:
    """Arrays of one video for the per-frame CSV and the plots, plus its metrics."""

    name: str
    xc: np.ndarray          # (T, 2, 3) camera coordinates, nan where no tip/depth
    pred_world: np.ndarray  # (T, 2, 3) nan where not predicted
    fit_mask: np.ndarray    # (T, 2) bool
    eval_mask: np.ndarray   # (T, 2) bool
    threshold_z: np.ndarray | None  # (T, 2) metres
    metrics: dict[str, Any] = field(default_factory=dict)


@dataclass
class SourceScore:
    fits: dict[str, dict[str, Any]]
    summary: dict[str, Any]
    videos: list[VideoScore]
    notes: list[str]


def _fit_groups(videos: list[VideoData], scope: str) -> list[tuple[str, list[int]]]:
    if scope == "dataset":
        return [("dataset", list(range(len(videos))))]
    if scope == "video":
        return [(v.name, [i]) for i, v in enumerate(videos)]
    raise EvaluationError(f"--fit-scope must be one of {FIT_SCOPES}, got {scope!r}")


def _regression(pairs: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, Any]:
    pred = np.concatenate([p for p, _ in pairs]) if pairs else np.zeros((0, 3))
    gt = np.concatenate([g for _, g in pairs]) if pairs else np.zeros((0, 3))
    return regression_errors(pred, gt)


def _pick_fit_points(
    pts: list[tuple[int, int]], tool_index: int, group: int, gname: str, opts: ScoreOptions
) -> list[tuple[int, int]]:
    """The seeded fit sample from ``(video position, frame)`` candidates of one tool."""
    tool = TOOLS[tool_index]
    where = "the selected videos" if gname == "dataset" else gname
    if not pts:
        raise EvaluationError(
            f"the {tool} tool is never predicted visible with a tip, depth and kinematics in "
            f"{where}; the fit needs at least {MIN_FIT_POINTS} such frames: check the label "
            "source (labeltool status) or leave those videos out with --videos"
        )
    scope = "" if gname == "dataset" else f" in {gname}"
    pick = sample_fit_indices(
        len(pts), opts.fit_frames, seed=(opts.seed, tool_index, group),
        what=f"frames with a {tool}-tool tip, depth and kinematics{scope}",
    )
    return [pts[j] for j in pick]


def check_fit_frames(videos: list[VideoData], tips: list[Tips], opts: ScoreOptions) -> None:
    """Fail early (before any depth is computed) when the fit cannot be drawn."""
    for gi, (gname, members) in enumerate(_fit_groups(videos, opts.fit_scope)):
        for k in range(2):
            pts = [(i, int(t)) for i in members for t in np.flatnonzero(tips[i].visible[:, k] & videos[i].has_kin)]
            _pick_fit_points(pts, k, gi, gname, opts)


def score_source(
    videos: list[VideoData], tips: list[Tips], depths: list[np.ndarray], opts: ScoreOptions
) -> SourceScore:
    """Fit, predict and score one source over ``videos`` (lists aligned by position)."""
    notes: list[str] = []
    xcs, eligible = [], []
    for v, tp, d in zip(videos, tips, depths):
        xc = np.full((v.n_frames, 2, 3), np.nan)
        vis = tp.visible & np.isfinite(d)
        if np.any(vis):
            xc[vis] = camera_xyz(opts.camera, tp.tip_xy[vis], d[vis], v.intrinsics)
        xcs.append(xc)
        eligible.append(vis & v.has_kin[:, None] & np.all(np.isfinite(xc), axis=-1))

    fits: dict[tuple[int, int], AffineFit] = {}  # (video position, tool) -> its fit
    fit_json: dict[str, dict[str, Any]] = {}
    fit_masks = [np.zeros((v.n_frames, 2), bool) for v in videos]
    for gi, (gname, members) in enumerate(_fit_groups(videos, opts.fit_scope)):
        for k, tool in enumerate(TOOLS):
            pts = [(i, int(t)) for i in members for t in np.flatnonzero(eligible[i][:, k])]
            chosen = _pick_fit_points(pts, k, gi, gname, opts)
            try:
                fit = fit_affine(np.stack([xcs[i][t, k] for i, t in chosen]),
                                 np.stack([videos[i].gt_world[t, k] for i, t in chosen]))
            except FitError as exc:
                where = "" if gname == "dataset" else f" of {gname}"
                raise FitError(f"{tool}-tool fit{where}: {exc}") from None
            for i, t in chosen:
                fit_masks[i][t, k] = True
            for i in members:
                fits[(i, k)] = fit
            fit_json[f"{gname}/{tool}"] = fit.to_json()

    scores: list[VideoScore] = []
    pairs: dict[str, list] = {"left": [], "right": [], "both": []}
    tap: dict[str, list] = {"left": [], "right": [], "both": []}
    for i, (v, tp) in enumerate(zip(videos, tips)):
        pred = np.full((v.n_frames, 2, 3), np.nan)
        for k in range(2):
            pred[:, k] = fits[(i, k)].apply(xcs[i][:, k])
        ev = tp.covered & v.has_kin[:, None] & ~fit_masks[i]
        scored = ev & tp.visible & np.all(np.isfinite(pred), axis=-1)
        vs = VideoScore(name=v.name, xc=xcs[i], pred_world=pred, fit_mask=fit_masks[i], eval_mask=ev, threshold_z=None)
        for k, tool in enumerate(TOOLS):
            pair = (pred[scored[:, k], k], v.gt_world[scored[:, k], k])
            vs.metrics[tool] = regression_errors(*pair)
            pairs[tool].append(pair)
            pairs["both"].append(pair)
        vs.metrics["both"] = _regression([(pred[scored[:, k], k], v.gt_world[scored[:, k], k]) for k in range(2)])
        vs.threshold_z, origin, why = _threshold_geometry(v, [fits[(i, 0)], fits[(i, 1)]], opts)
        if vs.threshold_z is None or v.intrinsics is None:
            why = why or "the video has no intrinsics (pass --intrinsics or set Video.camera)"
            notes.append(f"{v.name}: AJ/APD not computed: {why}")
        else:
            vs.metrics["tapvid3d"] = _tapvid(v, tp, pred, ev, vs.threshold_z, origin, opts, notes)
            for key in tap:
                tap[key].append(vs.metrics["tapvid3d"][key])
        scores.append(vs)
    summary = {tool: _regression(pairs[tool]) for tool in pairs}
    for key in tap:
        summary[key]["tapvid3d"] = mean_over_videos(tap[key]) if tap[key] else None
    return SourceScore(fits=fit_json, summary=summary, videos=scores, notes=notes)


def _threshold_geometry(
    v: VideoData, fits: list[AffineFit], opts: ScoreOptions
) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """``(z (T, 2), origin (2, T, 3) or None, reason when unavailable)``."""
    if v.gt_cam_z is not None:
        origin = None if v.camera_centre_world is None else np.broadcast_to(v.camera_centre_world, (2, v.n_frames, 3))
        return v.gt_cam_z, origin, ""
    if opts.camera == "paper" and not opts.metric_depth:
        return None, None, "relative depth in paper mode gives no metric camera depth (use --gt-dir or a metric backend)"
    z = np.stack([fits[k].invert(v.gt_world[:, k])[:, 2] for k in range(2)], axis=1)
    origin = None
    if opts.camera == "pinhole":
        origin = np.stack([np.broadcast_to(fits[k].camera_centre_xyz, (v.n_frames, 3)) for k in range(2)])
    return z, origin, ""


def _tapvid(
    v: VideoData, tp: Tips, pred: np.ndarray, ev: np.ndarray, z: np.ndarray,
    origin: np.ndarray | None, opts: ScoreOptions, notes: list[str],
) -> dict[str, Any]:
    if opts.scaling == "median" and origin is None:
        raise EvaluationError(
            "--scaling median scales about the camera centre, which paper mode does not know; "
            "use --camera pinhole or --gt-dir"
        )
    fx, fy = intrinsics_for_short_side(v.intrinsics.fx, v.intrinsics.fy, v.size_wh)
    bad = ev & v.gt_visible & ~(np.isfinite(z) & (z > 0))
    if np.any(bad):
        notes.append(f"{v.name}: {int(bad.sum())} points skipped in AJ/APD: the fit maps them behind the camera")
    ev = ev & ~bad
    z_safe = np.where(np.isfinite(z) & (z > 0), z, 1.0)
    out: dict[str, Any] = {}
    for key, rows in (("left", [0]), ("right", [1]), ("both", [0, 1])):
        keep = np.zeros_like(ev)
        keep[:, rows] = ev[:, rows]
        args = dict(
            gt_xyz=v.gt_world.transpose(1, 0, 2), pred_xyz=pred.transpose(1, 0, 2),
            gt_visible=v.gt_visible.T, pred_visible=tp.visible.T, fx=fx, fy=fy,
            depth_z=z_safe.T, evaluate=keep.T, scaling=opts.scaling, origin_xyz=origin,
        )
        try:
            out[key] = tapvid3d_metrics(**args)
        except ValueError as exc:  # median scaling with nothing visible in both
            notes.append(f"{v.name} ({key}): {exc}; scored without scaling")
            out[key] = tapvid3d_metrics(**dict(args, scaling="none"))
    return out
