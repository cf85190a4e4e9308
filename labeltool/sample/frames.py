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
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

SPREAD, HARD = "spread", "hard"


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


def pick_frames(
    n_frames: int,
    frame_difficulty: Mapping[int, float | None],
    *,
    cap: int | None,
    hard_fraction: float = 0.3,
    min_gap: int = 2,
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
    ranked = sorted((i for i, v in diff.items() if v is not None), key=lambda i: (-diff[i], i))
    hard: list[int] = []
    for use_gap in (True, False):
        for i in ranked:
            if len(hard) >= n_hard:
                break
            if i in chosen or (use_gap and any(abs(i - j) < min_gap for j in hard)):
                continue
            hard.append(i)
            chosen[i] = HARD
    return [FramePick(i, chosen[i], diff.get(i)) for i in sorted(chosen)]
