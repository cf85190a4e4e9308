"""Zero-shot difficulty signals and strata (pure: rows in, numbers and keys out).

Difficulty comes from what a proposer left in each proposal: its ``score`` and the per-frame
``flags`` it computed (``iou_prev``: mask IoU with the same tool in the previous frame;
``tip_jump_px``: how far the tip moved since the previous frame; ``tool_missing``: the
proposer found no such tool). Each signal becomes a *badness* in ``[0, 1]``:

==================  ==========================================================
component           badness
==================  ==========================================================
``score``           ``1 - mean score``
``consistency``     ``1 - mean iou_prev``
``jitter``          ``min(1, mean tip_jump_px / JITTER_SCALE_PX)``
``missing``         fraction of frames where a tool is flagged missing
``propagation``     ``1 - mean propagation_confidence`` (labels a propagation wrote)
==================  ==========================================================

and the difficulty is the mean of the components that have data (a proposer that writes no
``iou_prev`` simply leaves that component out). The same formula, applied to the one or two
proposals of a single frame (:func:`frame_difficulty`), picks the hard frames of a video
(:func:`signals_to_frame_difficulty`) and orders the correction queue
(:mod:`labeltool.curate.queue`): there is one difficulty formula. The ``propagation`` component
extends it for labels carried forward by :mod:`labeltool.curate.propagation`, which writes
``flags["propagation_confidence"]`` (forward-backward flow consistency, or flow/SAM 2
agreement): a proposer's labels have no such flag, so their difficulty is what it was, and a
low-confidence propagated frame rises in the queue.

Videos are binned by quantiles of their difficulty (:func:`quantile_bins`); a video with no
proposals is ``unscored`` and forms its own bin. A stratum key joins the chosen factors,
``skill/surgeon/difficulty`` (e.g. ``"N/B/hard"``), with ``*`` for a factor left out; which
factors are used is decided by :func:`choose_levels` (see its docstring for sparse strata).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

JITTER_SCALE_PX = 20.0  # a mean frame-to-frame tip jump this large counts as fully jittery
UNSCORED = "unscored"
FACTORS = ("skill", "surgeon", "difficulty")
# Coarser and coarser keys, tried in this order when the finer one has more strata than seats.
LEVEL_FALLBACKS: tuple[tuple[str, ...], ...] = (
    ("skill", "surgeon", "difficulty"),
    ("skill", "difficulty"),
    ("difficulty",),
    (),
)


@dataclass(frozen=True)
class ProposalSignal:
    """The difficulty-relevant part of one proposal (one tool in one frame)."""

    frame_index: int
    tool: str
    score: float | None = None
    iou_prev: float | None = None
    tip_jump_px: float | None = None
    tool_missing: bool = False
    propagation_confidence: float | None = None

    @classmethod
    def from_flags(
        cls, *, frame_index: int, tool: str, score: float | None, flags: Mapping[str, Any] | None
    ) -> ProposalSignal:
        flags = flags or {}
        return cls(
            frame_index=int(frame_index),
            tool=tool,
            score=_finite(score),
            iou_prev=_finite(flags.get("iou_prev")),
            tip_jump_px=_finite(flags.get("tip_jump_px")),
            tool_missing=bool(flags.get("tool_missing", False)),
            propagation_confidence=_finite(flags.get("propagation_confidence")),
        )


@dataclass(frozen=True)
class Difficulty:
    """A video's zero-shot figures and the combined difficulty (``None`` without data)."""

    mean_score: float | None
    mean_iou_prev: float | None
    tip_jitter_px: float | None
    missing_frac: float | None
    n_proposals: int
    n_frames: int
    value: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "difficulty": _round(self.value),
            "mean_score": _round(self.mean_score),
            "mean_iou_prev": _round(self.mean_iou_prev),
            "tip_jitter_px": _round(self.tip_jitter_px),
            "missing_frac": _round(self.missing_frac),
            "n_proposals": self.n_proposals,
            "n_frames": self.n_frames,
        }


def _finite(value: Any) -> float | None:
    if value is None or isinstance(value, bool):
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _round(value: float | None, digits: int = 4) -> float | None:
    return None if value is None else round(float(value), digits)


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    if not vals:
        return None
    # Few values (a frame's signals, the components): numpy sums fewer than 8 in order too, so
    # this is the same number without numpy's call overhead (the queue runs it after every save).
    return sum(vals) / len(vals) if len(vals) < 8 else float(np.mean(vals))


def components_to_difficulty(
    *, mean_score: float | None, mean_iou_prev: float | None,
    tip_jitter_px: float | None, missing_frac: float | None, mean_propagation: float | None = None,
) -> float | None:
    """Mean of the available badness components (see the module docstring)."""
    parts = [
        None if mean_score is None else 1.0 - mean_score,
        None if mean_iou_prev is None else 1.0 - mean_iou_prev,
        None if tip_jitter_px is None else min(1.0, tip_jitter_px / JITTER_SCALE_PX),
        missing_frac,
        None if mean_propagation is None else 1.0 - mean_propagation,
    ]
    value = _mean(parts)
    return None if value is None else min(max(float(value), 0.0), 1.0)


def signals_to_difficulty(signals: Sequence[ProposalSignal]) -> Difficulty:
    """Video-level figures from all its proposals (one per frame and tool)."""
    frames: dict[int, bool] = {}
    for s in signals:
        frames[s.frame_index] = frames.get(s.frame_index, False) or s.tool_missing
    mean_score = _mean(s.score for s in signals)
    mean_iou = _mean(s.iou_prev for s in signals)
    jitter = _mean(s.tip_jump_px for s in signals)
    missing = float(np.mean(list(frames.values()))) if frames else None
    return Difficulty(
        mean_score=mean_score, mean_iou_prev=mean_iou, tip_jitter_px=jitter, missing_frac=missing,
        n_proposals=len(signals), n_frames=len(frames),
        value=components_to_difficulty(
            mean_score=mean_score, mean_iou_prev=mean_iou, tip_jitter_px=jitter, missing_frac=missing,
            mean_propagation=_mean(s.propagation_confidence for s in signals),
        ),
    )


def frame_difficulty(signals: Sequence[ProposalSignal]) -> float | None:
    """One frame's difficulty from its proposals (one per tool): the same formula, with
    ``missing`` 1 when a tool is flagged missing; ``None`` without proposals."""
    if not signals:
        return None
    return components_to_difficulty(
        mean_score=_mean(s.score for s in signals),
        mean_iou_prev=_mean(s.iou_prev for s in signals),
        tip_jitter_px=_mean(s.tip_jump_px for s in signals),
        missing_frac=1.0 if any(s.tool_missing for s in signals) else 0.0,
        mean_propagation=_mean(s.propagation_confidence for s in signals),
    )


def signals_to_frame_difficulty(signals: Sequence[ProposalSignal]) -> dict[int, float | None]:
    """Per-frame difficulty (:func:`frame_difficulty` of each frame's proposals)."""
    by_frame: dict[int, list[ProposalSignal]] = {}
    for s in signals:
        by_frame.setdefault(s.frame_index, []).append(s)
    return {f: frame_difficulty(ss) for f, ss in sorted(by_frame.items())}


def bin_labels(n_bins: int) -> list[str]:
    if n_bins < 1:
        raise ValueError(f"need at least 1 difficulty bin, got {n_bins}; pass --bins 1 or more")
    return {1: ["all"], 2: ["easy", "hard"], 3: ["easy", "medium", "hard"]}.get(
        n_bins, [f"q{i + 1}" for i in range(n_bins)]
    )


def quantile_bins(
    values: Mapping[str, float | None], n_bins: int = 3
) -> tuple[dict[str, str], list[float]]:
    """Bin each name's difficulty by quantiles of all scored values.

    Returns ``(name -> bin label, inner edges)``. Edges are the ``i / n_bins`` quantiles
    (linear interpolation); a value equal to an edge goes to the lower bin, so equal values
    always share a bin. With fewer scored videos than bins, there are as many bins as videos.
    ``None`` values get the bin ``"unscored"``.
    """
    labels = bin_labels(n_bins)
    scored = {k: float(v) for k, v in values.items() if v is not None}
    if not scored:
        return {k: UNSCORED for k in values}, []
    k = min(n_bins, len(scored))
    labels = labels if k == n_bins else bin_labels(k)
    arr = np.array(sorted(scored.values()))
    edges = [float(np.quantile(arr, i / k)) for i in range(1, k)]
    out = {
        name: labels[int(np.searchsorted(edges, v, side="left"))] if name in scored else UNSCORED
        for name, v in ((n, scored.get(n)) for n in values)
    }
    return out, edges


def stratum_key(*, skill: str | None, surgeon: str | None, bin: str, levels: Sequence[str]) -> str:
    """``"skill/surgeon/difficulty"`` with ``*`` for factors not in ``levels``."""
    parts = {"skill": skill or "?", "surgeon": surgeon or "?", "difficulty": bin}
    return "/".join(parts[f] if f in levels else "*" for f in FACTORS)


def parse_levels(text: str) -> tuple[str, ...]:
    """``"skill,difficulty"`` → ``("skill", "difficulty")`` (factor order is always FACTORS)."""
    names = tuple(p.strip() for p in text.split(",") if p.strip())
    bad = [n for n in names if n not in FACTORS]
    if bad:
        raise ValueError(
            f"unknown stratum factor(s) {', '.join(bad)}; use 'auto' or a comma list of "
            f"{', '.join(FACTORS)}"
        )
    return tuple(f for f in FACTORS if f in names)


def choose_levels(
    facts: Sequence[tuple[str | None, str | None, str]], n: int,
    fallbacks: Sequence[tuple[str, ...]] = LEVEL_FALLBACKS,
) -> tuple[str, ...]:
    """The finest factor set whose non-empty strata number at most ``n``.

    ``facts`` holds ``(skill, surgeon, bin)`` per candidate video. Sparse strata: with the
    full key (skill × surgeon × difficulty) JIGSAWS has more strata than 15 seats, so the
    surgeon is dropped from the key (it is still spread round-robin inside each stratum),
    then the skill, and last the difficulty, until every stratum can get a video.
    """
    for levels in fallbacks:
        keys = {stratum_key(skill=s, surgeon=g, bin=b, levels=levels) for s, g, b in facts}
        if len(keys) <= n:
            return tuple(levels)
    return ()
