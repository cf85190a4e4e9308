"""What a sampling request asks for and what the sampler decided (plain data, no database).

:class:`SampleOptions` (the ``labeltool sample`` options, checked once), :class:`VideoDecision`
(one video's difficulty, stratum, decision and frames) and :class:`SamplePlan` (a whole batch,
with the table the CLI prints). :mod:`labeltool.sample.service` fills them from the store.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from labeltool.sample.frames import FramePick
from labeltool.sample.strata import FACTORS, Difficulty
from labeltool.store import StoreError

EXCLUDED = "excluded"


class SampleError(StoreError):
    """A sampling request that cannot be met; the message says what to change."""


@dataclass(frozen=True)
class SampleOptions:
    n: int = 15
    n_val: int = 5
    seed: int = 0
    exclude: tuple[str, ...] = ()
    n_bins: int = 3
    levels: tuple[str, ...] | None = None  # None: choose_levels decides ("auto")
    frames_per_video: int | None = 100     # None: every frame
    hard_fraction: float = 0.3
    proposer: str | None = None            # None: the latest proposal of any proposer
    include_picked: bool = False           # consider videos picked by an earlier batch again
    batch: str | None = None

    def check(self) -> None:
        if self.n < 1:
            raise SampleError(f"--n must be at least 1, got {self.n}")
        if not 0 <= self.n_val < self.n:
            raise SampleError(
                f"--val must lie in 0..{self.n - 1} (fewer than --n {self.n}) so that training "
                f"keeps at least one video; got {self.n_val}"
            )
        if self.n_bins < 1:
            raise SampleError(f"--bins must be at least 1, got {self.n_bins}")
        if self.frames_per_video is not None and self.frames_per_video < 1:
            raise SampleError("--frames-per-video must be at least 1, or 0 for every frame")
        if not 0.0 <= self.hard_fraction <= 1.0:
            raise SampleError(f"--hard-fraction must lie in [0, 1], got {self.hard_fraction}")
        if self.levels is not None and any(f not in FACTORS for f in self.levels):
            raise SampleError(f"--strata factors must come from {', '.join(FACTORS)}")


@dataclass
class VideoDecision:
    video_id: int
    name: str
    skill: str | None
    surgeon: str | None
    frame_count: int
    difficulty: Difficulty
    bin: str = "-"
    stratum: str = EXCLUDED
    picked: bool = False
    split: str | None = None
    excluded: str | None = None
    reason: dict[str, Any] = field(default_factory=dict)
    frames: list[FramePick] = field(default_factory=list)

    @property
    def decision(self) -> str:
        return self.split if self.picked else (EXCLUDED if self.excluded else "not picked")


@dataclass
class SamplePlan:
    batch: str
    options: SampleOptions
    levels: tuple[str, ...]
    split_levels: tuple[str, ...]
    bin_edges: list[float]
    seats: dict[str, int]
    decisions: list[VideoDecision]

    @property
    def picked(self) -> list[VideoDecision]:
        return [d for d in self.decisions if d.picked]

    def table(self) -> list[dict[str, Any]]:
        """One plain row per video (the ``--dry-run`` table and ``--json`` output)."""
        return [
            {
                "video": d.name, "skill": d.skill, "surgeon": d.surgeon,
                "difficulty": d.difficulty.to_dict()["difficulty"], "bin": d.bin,
                "stratum": d.stratum, "decision": d.decision,
                "frames": len(d.frames), "hard_frames": sum(f.reason == "hard" for f in d.frames),
                "why": d.reason.get("why", ""),
            }
            for d in self.decisions
        ]


def default_batch_name(seed: int) -> str:
    return f"sample-s{seed}-{datetime.now(UTC):%Y%m%d-%H%M%S}"
