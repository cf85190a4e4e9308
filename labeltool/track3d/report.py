"""The evaluation report: ``metrics.json``, ``table.md`` (like the paper's Table 1),
``per_frame.csv`` and 3D trajectory plots (like its Figure 4), all written into one folder.

Converters (``evaluation_to_json``, ``evaluation_to_table``, ``evaluation_to_rows``) are
pure; :func:`save_report` is the only function that writes files. In the table, errors are
metres and AJ/APD are percentages (the benchmark's 0..1 values times 100).
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from labeltool.record import TOOLS
from labeltool.track3d.evaluate import Evaluation
from labeltool.track3d.metrics import SHORT_SIDE_PX, THRESHOLDS_PX

CSV_COLUMNS = (
    "labels", "video", "frame_index", "source_index", "tool", "covered", "fit", "evaluated",
    "pred_visible", "gt_visible", "tip_u", "tip_v", "depth", "xc_0", "xc_1", "xc_2",
    "pred_x", "pred_y", "pred_z", "gt_x", "gt_y", "gt_z", "error_m", "threshold_depth_m",
)


def _clean(x: Any) -> Any:
    """JSON-safe copy: numpy → Python, nan/inf → None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def evaluation_to_json(ev: Evaluation) -> dict[str, Any]:
    videos = [
        {"name": v.name, "split": v.split, "frames": v.n_frames, "frames_with_kinematics": int(v.has_kin.sum()),
         "intrinsics": v.intrinsics.to_json() if v.intrinsics else None,
         "ground_truth_visibility": "synthetic" if v.gt_cam_z is not None else "kinematics rows"}
        for v in ev.videos
    ]
    sources = []
    for r in ev.results:
        per_video = [
            {"video": vs.name, **{k: vs.metrics.get(k) for k in ("left", "right", "both", "tapvid3d")}}
            for vs in r.score.videos
        ]
        sources.append({
            "labels": r.source.spec, "title": r.source.title, "fits": r.score.fits,
            "summary": r.score.summary, "per_video": per_video, "notes": r.score.notes,
        })
    return _clean({
        "options": ev.options.to_json(), "depth": ev.depth_info, "timing_s": ev.timing_s,
        "difficult_frames_left_out": ev.difficult_left_out,
        "tapvid3d": {"thresholds_px": list(THRESHOLDS_PX), "short_side_px": SHORT_SIDE_PX,
                     "aggregate": "mean over videos"},
        "videos": videos, "sources": sources,
    })


def _num(x: Any, digits: int = 5) -> str:
    return "-" if x is None or not math.isfinite(float(x)) else f"{float(x):.{digits}f}"


def _pct(x: Any) -> str:
    return "-" if x is None or not math.isfinite(float(x)) else f"{100 * float(x):.1f}"


def evaluation_to_table(ev: Evaluation) -> str:
    """Markdown: the summary table (one block of rows per label source), then per video."""
    o = ev.options
    lines = [
        "# 3D tooltip tracking", "",
        f"Depth: `{o.depth}` ({ev.depth_info.get('description', '')}); camera model `{o.camera}`; "
        f"fit `Xw = Xc·R + t` per tool on {o.fit_frames} frames per {o.fit_scope} (seed {o.seed}); "
        f"TAPVid-3D scaling `{o.scaling}`, thresholds {'/'.join(map(str, THRESHOLDS_PX))} px at a "
        f"{SHORT_SIDE_PX}-px short side. Errors in metres over the frames not used for the fit; AJ/APD in %."
        + (f" {ev.difficult_left_out} frames flagged difficult are left out (--include-difficult scores them)."
           if ev.difficult_left_out else ""),
        "",
        "| Tooltip detection | Tool | MAE (m) | RMSE (m) | Disp. error (m) | 3D-AJ | APD | Occ. acc. | Points |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ev.results:
        for key in ("left", "right", "both"):
            m = r.score.summary[key]
            tap = m.get("tapvid3d") or {}
            lines.append(
                f"| {r.source.title if key == 'left' else ''} | {key.capitalize()} | {_num(m['mae_m'])} | "
                f"{_num(m['rmse_m'])} | {_num(m['displacement_m'])} | {_pct(tap.get('average_jaccard'))} | "
                f"{_pct(tap.get('average_pts_within_thresh'))} | {_pct(tap.get('occlusion_accuracy'))} | "
                f"{m['n_points']} |"
            )
    lines += ["", "## Per video", "",
              "| Tooltip detection | Video | Disp. left (m) | Disp. right (m) | 3D-AJ | APD |", "|---|---|---|---|---|---|"]
    for r in ev.results:
        for vs in r.score.videos:
            tap = (vs.metrics.get("tapvid3d") or {}).get("both") or {}
            lines.append(
                f"| {r.source.title} | {vs.name} | {_num(vs.metrics['left']['displacement_m'])} | "
                f"{_num(vs.metrics['right']['displacement_m'])} | {_pct(tap.get('average_jaccard'))} | "
                f"{_pct(tap.get('average_pts_within_thresh'))} |"
            )
    notes = [n for r in ev.results for n in r.score.notes]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in dict.fromkeys(notes)]
    return "\n".join(lines) + "\n"


def evaluation_to_rows(ev: Evaluation):  # Iterator[dict]
    """One CSV row per label source, video, stored frame and tool."""
    for r in ev.results:
        for v, tp, d, vs in zip(ev.videos, r.tips, r.depths, r.score.videos):
            err = np.linalg.norm(vs.pred_world - v.gt_world, axis=-1)
            for t in range(v.n_frames):
                for k, tool in enumerate(TOOLS):
                    row = {
                        "labels": r.source.spec, "video": v.name, "frame_index": int(v.index[t]),
                        "source_index": int(v.source_index[t]), "tool": tool, "covered": int(tp.covered[t, k]),
                        "fit": int(vs.fit_mask[t, k]), "evaluated": int(vs.eval_mask[t, k]),
                        "pred_visible": int(tp.visible[t, k]), "gt_visible": int(v.gt_visible[t, k]),
                        "tip_u": tp.tip_xy[t, k, 0], "tip_v": tp.tip_xy[t, k, 1], "depth": d[t, k],
                        "xc_0": vs.xc[t, k, 0], "xc_1": vs.xc[t, k, 1], "xc_2": vs.xc[t, k, 2],
                        "pred_x": vs.pred_world[t, k, 0], "pred_y": vs.pred_world[t, k, 1],
                        "pred_z": vs.pred_world[t, k, 2], "gt_x": v.gt_world[t, k, 0],
                        "gt_y": v.gt_world[t, k, 1], "gt_z": v.gt_world[t, k, 2], "error_m": err[t, k],
                        "threshold_depth_m": vs.threshold_z[t, k] if vs.threshold_z is not None else float("nan"),
                    }
                    yield {c: ("" if isinstance(x, float) and not math.isfinite(x) else x) for c, x in row.items()}


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def save_trajectory_plot(path: Path, ev: Evaluation, video_pos: int, tool_index: int) -> None:
    """Predicted (each source) against ground-truth tip track of one video and tool, in 3D."""
    from matplotlib.figure import Figure

    v = ev.videos[video_pos]
    fig = Figure(figsize=(6.8, 5.4), dpi=100)
    ax = fig.add_subplot(projection="3d")
    gt = v.gt_world[:, tool_index] * 1000
    ax.plot(gt[:, 0], gt[:, 1], gt[:, 2], color="black", lw=1.6, label="ground truth (kinematics)")
    for r, color in zip(ev.results, ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple")):
        vs = r.score.videos[video_pos]
        pred = np.where(r.tips[video_pos].visible[:, tool_index, None], vs.pred_world[:, tool_index], np.nan) * 1000
        ax.plot(pred[:, 0], pred[:, 1], pred[:, 2], color=color, lw=1.0, marker=".", ms=3, label=f"predicted: {r.source.title}")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)", labelpad=10)
    ax.set_title(f"{v.name}: {TOOLS[tool_index]} tooltip")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def save_report(ev: Evaluation, out_dir: Path, *, plots: bool = True, progress: bool = False) -> list[Path]:
    """Write every output file into ``out_dir`` (created); returns the paths written."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} is a file; pass a folder for the report")
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "metrics.json", out / "table.md", out / "per_frame.csv"]
    written[0].write_text(json.dumps(evaluation_to_json(ev), indent=1) + "\n", encoding="utf-8")
    written[1].write_text(evaluation_to_table(ev), encoding="utf-8")
    with written[2].open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(evaluation_to_rows(ev))
    if plots:
        jobs = [(i, k) for i in range(len(ev.videos)) for k in range(2)]
        for i, k in tqdm(jobs, desc="plots", unit="plot", disable=not progress):
            path = out / f"trajectory_{_safe(ev.videos[i].name)}_{TOOLS[k]}.png"
            save_trajectory_plot(path, ev, i, k)
            written.append(path)
    return written
