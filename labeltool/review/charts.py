"""Dashboard charts as matplotlib figures (Agg, no display), and PNG rendering.

- :func:`progress_figure`: one stacked horizontal bar per video as a share of its expected
  labels: the done ones (accepted, rejected, absent), then the work in progress (corrected,
  still to do), then the labels nobody has touched;
- :func:`correction_figure`: histograms of correction size (``1 - IoU``) and tip
  displacement (pixels) between the first proposal and the human label;
- :func:`throughput_figure`: frames changed per hour, one bar per resident (per day, or per
  week, once the work spans more hours or days than a chart can show);
- :func:`effort_figure`: per proposer (``scratch`` included), edits per accepted label,
  active seconds per finished frame and the share of proposals accepted unmodified;
- :func:`models_figure`: per registered model in training order, its held-out median IoU
  and the edits per accepted label its proposals left (the loop: is the last model cheaper?).

Charts stay readable and cheap however large the store: the progress chart draws at most
:data:`MAX_BARS` bars (per video, else per stratum), the throughput chart at most
:data:`MAX_BARS` time buckets; figures use fixed margins (no layout solver) and fast PNG
compression.
"""

from __future__ import annotations

import io
import operator
from collections.abc import Sequence
from pathlib import Path
from typing import Any

SEGMENTS = (("accepted", "#2e7d32"), ("rejected", "#c62828"), ("absent", "#757575"),
            ("corrected", "#1565c0"), ("untouched", "#e0e0e0"))
MAX_BARS = 40
_COUNTS = ("labels", "to_do", "corrected", "accepted", "rejected", "absent")


def _segment(row: dict, key: str) -> int:
    """Labels of one bar segment; ``untouched`` = to do and not even corrected yet."""
    return row["to_do"] - row["corrected"] if key == "untouched" else row[key]


def _figure(size_wh: tuple[float, float], *, left_in: float = 0.6, bottom_in: float = 0.5, top_in: float = 0.2,
            right_in: float = 0.15):  # matplotlib Figure
    """A figure with fixed margins in inches (a layout solver costs more than the drawing)."""
    from matplotlib.figure import Figure

    w, h = size_wh
    fig = Figure(figsize=size_wh, dpi=100)
    fig.subplots_adjust(left=left_in / w, right=1 - right_in / w, bottom=bottom_in / h, top=1 - top_in / h,
                        wspace=0.3)
    return fig


def progress_bars(video_rows: Sequence[dict], max_bars: int = MAX_BARS) -> list[dict]:
    """One bar per video, or per stratum when there are more than ``max_bars`` videos (summed)."""
    rows = list(video_rows)
    if len(rows) <= max_bars:
        return rows
    groups: dict[str, dict] = {}
    for r in rows:
        g = groups.setdefault(r["stratum"], {"video": f"{r['stratum']} (0 videos)", "n": 0, **dict.fromkeys(_COUNTS, 0)})
        g["n"] += 1
        for k in _COUNTS:
            g[k] += r[k]
    for key, g in groups.items():
        g["video"] = f"{key} ({g.pop('n')} videos)"
        g["done_pct"] = round(100.0 * (g["labels"] - g["to_do"]) / g["labels"], 2) if g["labels"] else 0.0
    return [groups[k] for k in sorted(groups)]


def progress_figure(video_rows: Sequence[dict]):
    rows = progress_bars(video_rows)
    longest = max((len(r["video"]) for r in rows), default=8)
    fig = _figure((7.0, max(1.6, 0.35 * len(rows) + 1.0)), left_in=0.2 + 0.075 * longest, top_in=0.45, right_in=0.1)
    ax = fig.add_subplot()
    names = [r["video"] for r in rows]
    left = [0.0] * len(rows)
    for key, colour in SEGMENTS:
        share = [100.0 * _segment(r, key) / r["labels"] if r["labels"] else 0.0 for r in rows]
        label = "corrected (in progress)" if key == "corrected" else key
        ax.barh(names, share, left=left, color=colour, label=label)
        left = [a + b for a, b in zip(left, share)]
    for i, r in enumerate(rows):
        ax.text(101, i, f"{r['done_pct']:g}%", va="center", fontsize=8)
    ax.set_xlim(0, 112)
    ax.set_xlabel("% of labels (frame x tool)")
    ax.invert_yaxis()
    ax.legend(ncols=5, fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    if not rows:
        ax.text(0.5, 0.5, "no videos to annotate yet", ha="center", transform=ax.transAxes)
    return fig


def correction_figure(correction_rows: Sequence[dict]):
    fig = _figure((7.0, 2.8), left_in=0.65)
    ax1, ax2 = fig.subplots(1, 2)
    sizes = [r["correction"] for r in correction_rows]
    tips = [r["tip_px"] for r in correction_rows if r["tip_px"] is not None]
    ax1.hist(sizes, bins=[i / 20 for i in range(21)], color="#1565c0")
    ax1.set_xlabel("correction size (1 - IoU)")
    ax1.set_ylabel("labels")
    ax2.hist(tips, bins=20 if tips else 1, color="#ef6c00")
    ax2.set_xlabel("tip displacement (px)")
    from matplotlib.ticker import MaxNLocator

    for ax in (ax1, ax2):
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    for ax, vals in ((ax1, sizes), (ax2, tips)):
        if not vals:
            ax.text(0.5, 0.5, "no human labels yet", ha="center", transform=ax.transAxes)
    return fig


def throughput_buckets(throughput_rows: Sequence[dict], max_buckets: int = MAX_BARS) -> tuple[str, dict]:
    """``(unit, {(user, bucket): frames})``: per hour, else per day, else per ISO week."""
    from datetime import datetime

    hours = {r["hour"] for r in throughput_rows}
    def week(h: str) -> str:
        year, number, _ = datetime.strptime(h[:10], "%Y-%m-%d").isocalendar()
        return f"{year}-W{number:02d}"

    unit, key = "hour", str
    if len(hours) > max_buckets:
        unit, key = "day", operator.itemgetter(slice(0, 10))
        if len({h[:10] for h in hours}) > max_buckets:
            unit, key = "week", week
    frames: dict[tuple[str, str], int] = {}
    for r in throughput_rows:
        k = (r["user"], key(r["hour"]))
        frames[k] = frames.get(k, 0) + r["frames"]
    return unit, frames


def throughput_figure(throughput_rows: Sequence[dict]):
    """Grouped bars: frames changed per user in each clock hour (day, week) that saw any work."""
    from matplotlib.ticker import MaxNLocator

    fig = _figure((7.0, 2.8), bottom_in=0.75)
    ax = fig.add_subplot()
    unit, frames = throughput_buckets(throughput_rows)
    users = sorted({u for u, _ in frames})
    buckets = sorted({b for _, b in frames})
    width = 0.8 / max(1, len(users))
    for i, user in enumerate(users):
        xs = [h + (i - (len(users) - 1) / 2) * width for h in range(len(buckets))]
        ax.bar(xs, [frames.get((user, b), 0) for b in buckets], width=width, label=user)
    ax.set_xticks(range(len(buckets)), [b[5:] if unit != "week" else b for b in buckets], rotation=30, ha="right",
                  fontsize=7)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(f"frames / {unit}")
    if users:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no edits yet", ha="center", transform=ax.transAxes)
    return fig


def _bars(ax, names: list[str], values: list[float | None], colour: str, label: str) -> None:
    ax.bar(range(len(names)), [v or 0.0 for v in values], color=colour)
    for i, v in enumerate(values):
        ax.text(i, v or 0.0, "-" if v is None else f"{v:g}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=7)
    ax.set_title(label, fontsize=9)
    if not names:
        ax.text(0.5, 0.5, "nothing finished yet", ha="center", transform=ax.transAxes)


def effort_figure(effort: dict[str, Any]):
    """Three panels per proposer: edits per accepted label, active s per finished frame, unmodified %."""
    rows = effort.get("by_proposer") or []
    names = [str(r["proposer"]) for r in rows]
    fig = _figure((7.0, 2.8))
    axes = fig.subplots(1, 3)
    _bars(axes[0], names, [r["edits_per_label"] for r in rows], "#1565c0", "edits / accepted label")
    _bars(axes[1], names, [r["active_s_per_frame"] for r in rows], "#ef6c00", "active s / finished frame")
    _bars(axes[2], names, [r["unmodified_pct"] for r in rows], "#2e7d32", "% accepted unmodified")
    axes[2].set_ylim(0, 110)
    return fig


def models_figure(model_rows: Sequence[dict]):
    """Per model: held-out median IoU (seen and unseen videos) and edits per accepted label."""
    rows = list(model_rows)
    names = [str(r["name"]) for r in rows]
    fig = _figure((7.0, 2.8))
    ax1, ax2 = fig.subplots(1, 2)
    width = 0.4
    xs = range(len(rows))
    ax1.bar([x - width / 2 for x in xs], [r["val_iou"] or 0.0 for r in rows], width, color="#1565c0",
            label="held-out frames")
    ax1.bar([x + width / 2 for x in xs], [r["unseen_iou"] or 0.0 for r in rows], width, color="#90caf9",
            label="unseen videos")
    ax1.set_xticks(list(xs), names, rotation=20, ha="right", fontsize=7)
    ax1.set_ylim(0, 1.05)
    ax1.set_title("validation median IoU", fontsize=9)
    if rows:
        ax1.legend(fontsize=7, loc="lower right")
    else:
        ax1.text(0.5, 0.5, "no models yet (labeltool train)", ha="center", transform=ax1.transAxes)
    _bars(ax2, names, [r["edits_per_label"] for r in rows], "#6a1b9a", "edits / accepted label of its proposals")
    for ax in (ax1, ax2):  # a few models keep slim bars
        ax.set_xlim(-0.75, max(len(rows), 4) - 0.25)
    return fig


def figure_to_png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", pil_kwargs={"compress_level": 1})
    return buf.getvalue()


def report_figures(report: dict[str, Any]) -> dict[str, Any]:
    return {
        "progress": progress_figure(report["videos"]),
        "corrections": correction_figure(report["corrections"]),
        "throughput": throughput_figure(report["throughput"]),
        "effort": effort_figure(report["effort"]),
        "models": models_figure(report["models"]),
    }


def save_report_charts(report: dict[str, Any], out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in report_figures(report).items():
        path = out_dir / f"{name}.png"
        path.write_bytes(figure_to_png(fig))
        paths.append(path)
    return paths
