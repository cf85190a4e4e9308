"""Which frames of a picked video to annotate: an even spread plus the hardest frames (pure).

With a cap of ``C`` frames per video and a hard fraction ``h``:

- ``C - round(h * C)`` frames are spread evenly: frame ``floor((i + 0.5) * N / k)`` for
  ``i = 0 .. k-1`` (the middle of ``k`` equal segments of the ``N`` stored frames);
- ``round(h * C)`` frames are the hardest by the per-frame zero-shot difficulty
  (:func:`labeltool.sample.strata.signals_to_frame_difficulty`), hardest first, skipping
  frames already spread and frames closer than ``min_gap`` to a hard frame already taken
  (hard frames cluster in time; neighbours teach little). When the gap rule runs out of
  frames, the rest are taken without it; frames with no proposal are never "hard".
- Without a cap, or with a cap of at least ``N``, every frame is selected (``spread``).

:func:`rank_frames` is that "hardest first, with a gap" rule on its own; ``labeltool sample
--rank uncertainty`` (:mod:`labeltool.sample.uncertainty`) uses it on a model's uncertainty.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

SPREAD, HARD, UNCERTAIN = "spread", "hard", "uncertain"
MIN_GAP = 2  # frames closer than this to a frame already taken are taken only when nothing else is left


@dataclass(frozen=True)
class FramePick:
    frame_index: int
    reason: str  # "spread" | "hard"
    difficulty: float | None


def spread_indices(n_frames: int, k: int) -> list[int]:
    """``k`` evenly spread indices in ``0 .. n_frames-1`` (segment middles, unique, sorted)."""
    if n_frames <= 0 or k <= 0:
        return []
    k = min(k, n_frames)
    return sorted({int((i + 0.5) * n_frames / k) for i in range(k)})


def rank_frames(values: Mapping[int, float | None], n: int, *, skip: Iterable[int] = (),
                min_gap: int = MIN_GAP) -> list[int]:
    """Up to ``n`` frame indices, highest value first (ties: lower index first).

    Frames in ``skip`` and frames without a value are never taken; a frame closer than
    ``min_gap`` to one already taken is taken only when the others have run out.
    """
    skipped = set(skip)
    ranked = sorted((i for i, v in values.items() if v is not None and i not in skipped),
                    key=lambda i: (-float(values[i]), i))
    taken: list[int] = []
    for use_gap in (True, False):
        for i in ranked:
            if len(taken) >= n:
                return taken
            if i in taken or (use_gap and any(abs(i - j) < min_gap for j in taken)):
                continue
            taken.append(i)
    return taken


def pick_frames(
    n_frames: int,
    frame_difficulty: Mapping[int, float | None],
    *,
    cap: int | None,
    hard_fraction: float = 0.3,
    min_gap: int = MIN_GAP,
) -> list[FramePick]:
    """Frames to annotate in one video, sorted by frame index."""
    if not 0.0 <= hard_fraction <= 1.0:
        raise ValueError(f"hard fraction must lie in [0, 1], got {hard_fraction}")
    if cap is not None and cap < 1:
        raise ValueError(f"frames per video must be at least 1 (or 0 for all), got {cap}")
    diff = {int(k): v for k, v in frame_difficulty.items() if 0 <= int(k) < n_frames}
    if cap is None or cap >= n_frames:
        return [FramePick(i, SPREAD, diff.get(i)) for i in range(n_frames)]
    n_hard = int(round(hard_fraction * cap))
    chosen = {i: SPREAD for i in spread_indices(n_frames, cap - n_hard)}
    chosen.update({i: HARD for i in rank_frames(diff, n_hard, skip=chosen, min_gap=min_gap)})
    return [FramePick(i, chosen[i], diff.get(i)) for i in sorted(chosen)]
