"""Residents scored against gold frames: IoU and tip error per label, per resident, over time.

For every gold frame (:mod:`labeltool.curate.gold`) and tool whose lane-0 label is a reference
(accepted or absent), and every resident's label of it in their gold lane that is a person's
(``LabelStatus.HUMAN_MASK``: corrected, accepted or absent), :func:`gold_rows` gives the mask IoU
(two empty masks agree: 1.0; "absent" against a mask: 0.0) and the tip error in pixels (when
both have a tip). A label is **wrong** when its IoU is below :data:`WRONG_IOU` or its tip is
more than :data:`WRONG_TIP_PX` off. A resident is not scored against a reference they made.

:func:`gold_report` reads the store and returns ``by_resident`` (n, mean/median IoU, mean tip
error, wrong), ``over_time`` (the same per resident and UTC day of the label), and ``wrong``
(each wrong label with a link that opens the frame on the page, for a lead).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime

from labeltool.masks import RLE, rle_iou
from labeltool.record import LabelStatus
from labeltool.review.quality import tip_distance_px
from labeltool.store import Store

WRONG_IOU = 0.8
WRONG_TIP_PX = 10.0
SCORED = LabelStatus.HUMAN_MASK


@dataclass(frozen=True)
class GoldFact:
    resident: str
    video: str
    video_id: int
    frame_index: int
    tool: str
    status: str
    rle: RLE
    tip_xy: tuple[float, float] | None
    reference_rle: RLE
    reference_tip_xy: tuple[float, float] | None
    reference_author: str | None
    labelled_at: datetime


def frame_link(video_id: int, frame_index: int) -> str:
    """The page opened on a frame (the lead's view of it: lane 0, the reference)."""
    return f"/?video={int(video_id)}&frame={int(frame_index)}"


def gold_rows(facts: Iterable[GoldFact]) -> list[dict]:
    rows = []
    for f in facts:
        if f.status not in SCORED or f.reference_author == f.resident:
            continue
        iou = float(rle_iou(f.rle, f.reference_rle))
        tip = tip_distance_px(f.tip_xy, f.reference_tip_xy)
        rows.append({
            "resident": f.resident, "video": f.video, "frame": f.frame_index, "tool": f.tool, "status": f.status,
            "iou": round(iou, 4), "tip_px": None if tip is None else round(tip, 2),
            "wrong": bool(iou < WRONG_IOU or (tip is not None and tip > WRONG_TIP_PX)),
            "day": f.labelled_at.strftime("%Y-%m-%d"), "link": frame_link(f.video_id, f.frame_index),
        })
    return rows


def _summaries(rows: Sequence[dict], keys: Sequence[str]) -> list[dict]:
    """Per value of ``keys``: n, mean and median IoU, mean tip error (over rows with one), wrong."""
    import numpy as np

    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    out = []
    for key in sorted(groups):
        g = groups[key]
        tips = [r["tip_px"] for r in g if r["tip_px"] is not None]
        out.append({**dict(zip(keys, key)), "n": len(g), "mean_iou": round(float(np.mean([r["iou"] for r in g])), 4),
                    "median_iou": round(float(np.median([r["iou"] for r in g])), 4),
                    "mean_tip_px": round(float(np.mean(tips)), 2) if tips else None,
                    "wrong": sum(int(r["wrong"]) for r in g)})
    return out


def gold_report(store: Store) -> dict:
    """``{"gold_frames", "rows", "by_resident", "over_time", "wrong"}`` (JSON-safe)."""
    from labeltool.curate.users import GOLD_LANE_OFFSET
    from labeltool.store.gold import gold_labels, gold_listing
    from labeltool.store.labels import record_from_row
    from labeltool.store.users import list_users

    def _read(session) -> tuple[list[GoldFact], int]:
        names = {u.id: u.name for u in list_users(session)}
        rows = gold_labels(session)
        refs = {(lab.frame_id, lab.tool): (record_from_row(lab), author) for lab, _v, _vid, _i, author in rows
                if lab.lane == 0 and lab.status in LabelStatus.values(LabelStatus.EXPORTABLE)}
        facts = []
        for lab, video, vid, index, _author in rows:
            if lab.lane < GOLD_LANE_OFFSET or (lab.frame_id, lab.tool) not in refs:
                continue
            ref, ref_author = refs[(lab.frame_id, lab.tool)]
            rec = record_from_row(lab)
            facts.append(GoldFact(
                resident=names.get(lab.lane - GOLD_LANE_OFFSET, f"user {lab.lane - GOLD_LANE_OFFSET}"), video=video,
                video_id=vid, frame_index=index, tool=lab.tool, status=lab.status, rle=rec.rle, tip_xy=rec.tip_xy,
                reference_rle=ref.rle, reference_tip_xy=ref.tip_xy, reference_author=ref_author,
                labelled_at=lab.updated_at,
            ))
        return facts, len(gold_listing(session))

    facts, n_gold = store.read(_read)
    rows = gold_rows(facts)
    return {
        "gold_frames": n_gold,
        "rows": rows,
        "by_resident": _summaries(rows, ["resident"]),
        "over_time": _summaries(rows, ["resident", "day"]),
        "wrong": [r for r in rows if r["wrong"]],
    }


def gold_figure(over_time: Sequence[dict]):  # matplotlib Figure
    """Mean IoU and mean tip error against gold per resident and day (one line each)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 2.6), dpi=100, layout="constrained")
    iou_ax, tip_ax = fig.subplots(1, 2)
    days = sorted({r["day"] for r in over_time})
    for resident in sorted({r["resident"] for r in over_time}):
        mine = {r["day"]: r for r in over_time if r["resident"] == resident}
        xs = [i for i, d in enumerate(days) if d in mine]
        iou_ax.plot(xs, [mine[days[i]]["mean_iou"] for i in xs], marker="o", label=resident)
        tips = [(i, mine[days[i]]["mean_tip_px"]) for i in xs if mine[days[i]]["mean_tip_px"] is not None]
        tip_ax.plot([i for i, _ in tips], [t for _, t in tips], marker="o", label=resident)
    for ax, name in ((iou_ax, "mean IoU vs gold"), (tip_ax, "mean tip error vs gold (px)")):
        ax.set_title(name, fontsize=9)
        ax.set_xticks(range(len(days)), days, rotation=30, ha="right", fontsize=7)
        if not over_time:
            ax.text(0.5, 0.5, "no gold labels yet", ha="center", transform=ax.transAxes)
    iou_ax.axhline(WRONG_IOU, color="#b91c1c", lw=0.8, ls="--")
    iou_ax.set_ylim(0, 1.02)
    tip_ax.set_ylim(bottom=0)
    if over_time:
        iou_ax.legend(fontsize=7)
    return fig
