"""Seeded stores for sampler and dashboard tests: many tiny videos with known difficulty.

Each video gets a latent difficulty ``d`` in ``[0, 1]``; its proposals then carry
``score = 1 - d``, ``flags.iou_prev = 1 - d``, ``flags.tip_jump_px = 20 d`` and
``flags.tool_missing`` on the first ``round(d * frames / 2)`` frames of the right tool, so
the sampler's difficulty is an exact, known function of ``d`` (no noise unless asked).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeltool.images import bgr_to_jpeg
from labeltool.record import LabelRecord
from labeltool.store import Store
from labeltool.store.labels import apply_proposal
from labeltool.store.models import Run
from labeltool.store.videos import NewFrame, NewVideo, insert_video

H, W = 16, 16
# JIGSAWS Suturing: novices B, G, H, I; intermediates C, F; experts D, E.
SURGEON_SKILL = {"B": "N", "C": "I", "D": "E", "E": "E", "F": "I", "G": "N", "H": "N", "I": "N"}
SURGEONS = tuple(SURGEON_SKILL)


@dataclass(frozen=True)
class VideoSpec:
    name: str
    surgeon: str
    difficulty: float
    frames: int = 8

    @property
    def skill(self) -> str:
        return SURGEON_SKILL[self.surgeon]


def video_specs(n_videos: int, *, seed: int = 0, frames: int = 8) -> list[VideoSpec]:
    """``n_videos`` trials cycling over the eight surgeons, with seeded difficulties."""
    rng = np.random.default_rng(seed)
    specs = []
    for i in range(n_videos):
        surgeon = SURGEONS[i % len(SURGEONS)]
        trial = i // len(SURGEONS) + 1
        specs.append(VideoSpec(f"Suturing_{surgeon}{trial:03d}", surgeon, float(rng.uniform(0, 1)), frames))
    return specs


def tool_mask(x0: int, x1: int, y0: int = 4, y1: int = 10) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[y0:y1, x0:x1] = True
    return m


def new_video(spec: VideoSpec, jpeg: bytes) -> NewVideo:
    return NewVideo(
        name=spec.name, source_path=f"/data/{spec.name}.avi", content_hash=spec.name.ljust(64, "0")[:64],
        native_fps=30.0, stored_fps=15.0, native_size_wh=(W, H), size_wh=(W, H),
        native_frame_count=2 * spec.frames,
        frames=[NewFrame(index=i, source_index=2 * i, timestamp_s=2 * i / 30, jpeg=jpeg) for i in range(spec.frames)],
        task="Suturing", trial=spec.name.split("_")[1], surgeon=spec.surgeon, skill_level=spec.skill,
    )


def add_videos(store: Store, specs: list[VideoSpec], *, proposer: str = "classical") -> int:
    """Insert the videos and one run of proposals with the spec's difficulty; returns the run id."""
    jpeg = bgr_to_jpeg(np.full((H, W, 3), 90, np.uint8))

    def work(s):
        run = Run(proposer=proposer, code_version="test", status="finished")
        s.add(run)
        s.flush()
        for spec in specs:
            video = insert_video(s, new_video(spec, jpeg))
            d = spec.difficulty
            n_missing = int(round(d * spec.frames / 2))
            for frame in video.frames:
                for tool, x0 in (("left", 1), ("right", 9)):
                    missing = tool == "right" and frame.index < n_missing
                    flags = {"iou_prev": 1 - d, "tip_jump_px": 20 * d, "tool_missing": missing}
                    if missing:
                        rec = LabelRecord.absent(tool=tool, size_hw=(H, W), score=1 - d, source=proposer, flags=flags)
                    else:
                        rec = LabelRecord.from_mask(
                            tool_mask(x0, x0 + 5), tool=tool, tip_xy=(x0 + 4.0, 9.0), score=1 - d,
                            source=proposer, flags=flags,
                        )
                    apply_proposal(s, rec, frame_id=frame.id, run_id=run.id)
        return run.id

    return store.write(work)


def expected_difficulty(spec: VideoSpec) -> float:
    """The sampler's difficulty for a spec, computed by hand from the module's formula."""
    d = spec.difficulty
    missing = int(round(d * spec.frames / 2)) / spec.frames
    return (d + d + min(1.0, 20 * d / 20.0) + missing) / 4


