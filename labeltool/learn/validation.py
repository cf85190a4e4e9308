"""Which curated frames a model trains on and which it is scored on; the score (pure).

**Split** (:func:`holdout_split`): within each training video, a seeded ``val_fraction`` of
its curated frames is held out (none when it has fewer than ``min_train + 1``; at least one
frame always trains); every curated frame of a video outside the training set (``--videos``,
``--split``) is an *unseen* frame. **Score** (:func:`score_predictions`): per tool, the mask
IoU on frames where the curated tool has at least ``min_area_px`` pixels, and the tip error
in pixels where the curated label has a visible tip; medians per group (``seen`` held-out
frames, ``unseen`` videos) and overall.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from labeltool.masks import mask_iou
from labeltool.record import TOOLS, LabelRecord

MIN_AREA_PX = 50


@dataclass(frozen=True)
class Split:
    train: list[int]          # frame ids
    held_out: list[int]       # frame ids of training videos, not trained on
    unseen: list[int]         # frame ids of curated videos outside the training set


def holdout_split(frames_by_video: dict[str, list[int]], train_videos: Iterable[str], *, val_fraction: float = 0.2,
                  seed: int = 0, min_train: int = 1) -> Split:
    """Frame-level held-out frames within the training videos plus every other video's frames."""
    train_set = set(train_videos)
    rng = np.random.default_rng(seed)
    train, held, unseen = [], [], []
    for video in sorted(frames_by_video):
        ids = sorted(frames_by_video[video])
        if video not in train_set:
            unseen += ids
            continue
        n_val = int(np.floor(len(ids) * val_fraction))
        n_val = min(n_val, len(ids) - min_train) if len(ids) > min_train else 0
        chosen = set(rng.choice(ids, size=n_val, replace=False).tolist()) if n_val > 0 else set()
        held += [i for i in ids if i in chosen]
        train += [i for i in ids if i not in chosen]
    return Split(train=train, held_out=held, unseen=unseen)


def tool_errors(pred_mask: np.ndarray | None, pred_tip: tuple[float, float] | None, truth: LabelRecord
                ) -> tuple[float | None, float | None]:
    """``(IoU or None, tip error px or None)`` of one predicted tool against its curated label."""
    truth_mask = truth.mask
    iou = None
    if truth_mask.sum() >= MIN_AREA_PX:
        iou = mask_iou(pred_mask if pred_mask is not None else np.zeros_like(truth_mask), truth_mask)
    tip = None
    if truth.visible and truth.tip_xy is not None:
        tip = float("inf") if pred_tip is None else float(np.hypot(pred_tip[0] - truth.tip_xy[0],
                                                                    pred_tip[1] - truth.tip_xy[1]))
    return iou, tip


def _median(xs: Sequence[float]) -> float | None:
    return round(float(np.median(xs)), 4) if xs else None


def summarise(errors: Sequence[tuple[str, float | None, float | None]]) -> dict:
    """``{iou_median, tip_px_median, n_iou, n_tip, per_tool}`` from ``(tool, iou, tip)`` rows."""
    out: dict = {"per_tool": {}}
    for tool in (*TOOLS, None):
        rows = [e for e in errors if tool is None or e[0] == tool]
        ious = [e[1] for e in rows if e[1] is not None]
        tips = [e[2] for e in rows if e[2] is not None]
        entry = {"iou_median": _median(ious), "tip_px_median": _median(tips), "n_iou": len(ious), "n_tip": len(tips)}
        if tool is None:
            out.update(entry)
        else:
            out["per_tool"][tool] = entry
    return out


def score_predictions(groups: dict[str, list[tuple[dict, dict[str, LabelRecord]]]]) -> dict:
    """Scores per group and overall.

    ``groups`` maps ``seen`` / ``unseen`` to ``(prediction, truth)`` pairs, where a prediction
    is ``{tool: (mask or None, tip or None)}`` and the truth ``{tool: LabelRecord}``.
    """
    out: dict = {}
    everything: list[tuple[str, float | None, float | None]] = []
    for group, pairs in groups.items():
        rows = []
        for pred, truth in pairs:
            for tool in TOOLS:
                mask, tip = pred.get(tool, (None, None))
                iou, tip_err = tool_errors(mask, tip, truth[tool])
                rows.append((tool, iou, tip_err))
        out[group] = {"frames": len(pairs), **summarise(rows)}
        everything += rows
    out["all"] = {"frames": sum(len(p) for p in groups.values()), **summarise(everything)}
    return out
