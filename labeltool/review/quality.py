"""Label quality: how far people moved the zero-shot labels, and how far two people agree (pure).

**Corrections.** For every curated (lane 0) label whose mask is a person's
(``LabelStatus.HUMAN_MASK``: ``corrected``, ``accepted`` or ``absent``), compare the *first
proposal* (the ``after`` of the label's first ``propose`` revision, else the earliest stored
proposal for that frame and tool) with the
current human label: mask IoU (two empty masks agree: 1.0) and tip displacement in pixels
(only when both have a tip). ``rejected`` labels are left out: their mask is not a human one.
``correction = 1 - IoU``; a label is *unchanged* when IoU is 1 and the tip did not move.

**Agreement.** For every frame and tool where lane 0 and lane 1 hold a human label
(``LabelStatus.HUMAN_MASK``) by two different people: mask IoU and tip
distance in pixels. Frames either lane flags *difficult* are left out unless asked for
(``include_difficult``; ``labeltool progress --include-difficult``).

Summaries (:func:`summarise`) group rows by any key and report ``n``, mean and median IoU,
mean and median tip pixels (over rows with a tip distance) and the share unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from labeltool.masks import RLE, rle_iou
from labeltool.record import LabelStatus

COMPARED = LabelStatus.HUMAN_MASK  # labels whose mask and tip a person made or confirmed


@dataclass(frozen=True)
class CorrectionFact:
    video: str
    stratum: str
    proposer: str
    resident: str | None
    frame_id: int
    frame_index: int
    tool: str
    status: str
    proposal_rle: RLE | None
    proposal_tip_xy: tuple[float, float] | None
    human_rle: RLE | None
    human_tip_xy: tuple[float, float] | None
    iou: float | None = None  # known already (the report's memo): the RLEs are not needed


@dataclass(frozen=True)
class AgreementFact:
    video: str
    frame_id: int
    frame_index: int
    tool: str
    user_a: str
    user_b: str
    rle_a: RLE | None
    rle_b: RLE | None
    tip_a_xy: tuple[float, float] | None
    tip_b_xy: tuple[float, float] | None
    difficult: bool = False  # either lane flags the frame difficult
    iou: float | None = None  # known already (the report's memo): the RLEs are not needed


def tip_distance_px(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float | None:
    if a is None or b is None:
        return None
    return float(math.hypot(a[0] - b[0], a[1] - b[1]))


def _r(v: float | None, digits: int = 4) -> float | None:
    return None if v is None else round(float(v), digits)


def corrections_to_rows(facts: Iterable[CorrectionFact]) -> list[dict]:
    """One row per compared label: IoU, correction size, tip displacement."""
    rows = []
    for f in facts:
        if f.status not in COMPARED:
            continue
        iou = f.iou if f.iou is not None else rle_iou(f.proposal_rle, f.human_rle)
        tip = tip_distance_px(f.proposal_tip_xy, f.human_tip_xy)
        rows.append({
            "video": f.video, "stratum": f.stratum, "proposer": f.proposer, "resident": f.resident,
            "frame_id": f.frame_id, "frame": f.frame_index, "tool": f.tool, "status": f.status,
            "iou": _r(iou, 6), "correction": _r(1.0 - iou, 6), "tip_px": _r(tip, 6),
            "unchanged": bool(iou >= 1.0 - 1e-9 and (tip is None or tip < 1e-6)),
        })
    return rows


def agreements_to_rows(facts: Iterable[AgreementFact], *, include_difficult: bool = False) -> list[dict]:
    """One row per doubly labelled frame and tool (frames flagged difficult only with ``include_difficult``)."""
    return [
        {
            "video": f.video, "frame_id": f.frame_id, "frame": f.frame_index, "tool": f.tool,
            "pair": " / ".join(sorted((f.user_a, f.user_b))),
            "iou": _r(f.iou if f.iou is not None else rle_iou(f.rle_a, f.rle_b), 6),
            "tip_px": _r(tip_distance_px(f.tip_a_xy, f.tip_b_xy), 6),
            "difficult": f.difficult,
        }
        for f in facts
        if include_difficult or not f.difficult
    ]


def _stats(rows: Sequence[dict]) -> dict:
    ious = [r["iou"] for r in rows]
    tips = [r["tip_px"] for r in rows if r["tip_px"] is not None]
    out = {
        "n": len(rows),
        "mean_iou": _r(np.mean(ious)) if ious else None,
        "median_iou": _r(np.median(ious)) if ious else None,
        "n_tip": len(tips),
        "mean_tip_px": _r(np.mean(tips), 3) if tips else None,
        "median_tip_px": _r(np.median(tips), 3) if tips else None,
    }
    if rows and "unchanged" in rows[0]:
        out["unchanged_pct"] = round(100.0 * sum(r["unchanged"] for r in rows) / len(rows), 2)
    return out


def summarise(rows: Sequence[dict], by: str | None) -> list[dict]:
    """Summary per value of ``by`` (or one overall row for ``by=None``), sorted by that value."""
    if by is None:
        return [{"group": "all", **_stats(rows)}] if rows else []
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(str(r[by] if r[by] is not None else "-"), []).append(r)
    return [{by: key, **_stats(groups[key])} for key in sorted(groups)]
