"""Surgeons, skill levels and how skill shows in motion and in GRS scores (as in JIGSAWS).

JIGSAWS has eight surgeons B..I; B, G, H and I are novices, C and F intermediates, D and E
experts. Here skill sets the motion style (tempo, tremor, hesitations, overshoot, tool
exits) and the Global Rating Score (six items scored 1..5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SURGEONS = ("B", "C", "D", "E", "F", "G", "H", "I")
SURGEON_SKILL = {"B": "N", "C": "I", "D": "E", "E": "E", "F": "I", "G": "N", "H": "N", "I": "N"}
GRS_ITEMS = (
    "respect_for_tissue",
    "suture_needle_handling",
    "time_and_motion",
    "flow_of_operation",
    "overall_performance",
    "quality_of_final_product",
)


@dataclass(frozen=True)
class SkillProfile:
    """Motion style of one skill level; lengths in metres, rates in events per second."""

    level: str
    tempo: float  # multiplier on every phase duration (>1 = slower)
    tremor_m: float  # RMS 3-9 Hz tremor per axis
    wander_m: float  # RMS 0.2-1.5 Hz drift per axis
    pause_rate_hz: float  # hesitations (both hands freeze)
    pause_s: tuple[float, float]
    overshoot: float  # fractional overshoot of long moves (0 = none)
    waypoint_jitter_m: float  # spread of where a move ends
    regrasp_prob: float  # chance a grasp needs a second try
    exit_rate_hz: float  # tool excursions out of the view, per tool
    cross_prob: float  # chance a handover crosses the instruments
    grs_mean: float  # mean GRS item score


PROFILES = {
    "N": SkillProfile("N", 1.75, 0.00030, 0.0012, 0.22, (0.35, 1.1), 0.28, 0.0030, 0.45, 0.06, 0.55, 2.2),
    "I": SkillProfile("I", 1.30, 0.00016, 0.0007, 0.10, (0.25, 0.7), 0.14, 0.0018, 0.20, 0.035, 0.5, 3.1),
    "E": SkillProfile("E", 1.00, 0.00006, 0.0003, 0.03, (0.15, 0.4), 0.03, 0.0008, 0.05, 0.015, 0.45, 4.1),
}


def skill_of(surgeon: str) -> str:
    """JIGSAWS skill code ``N``/``I``/``E`` of a surgeon letter ``B``..``I``."""
    try:
        return SURGEON_SKILL[surgeon]
    except KeyError:
        raise ValueError(f"unknown surgeon {surgeon!r}; JIGSAWS surgeons are {', '.join(SURGEONS)}") from None


def sample_grs(rng: np.random.Generator, skill: str) -> list[int]:
    """Six GRS item scores (each 1..5) drawn around the skill level's mean."""
    base = PROFILES[skill].grs_mean + rng.normal(0.0, 0.35)
    items = np.clip(np.rint(base + rng.normal(0.0, 0.55, size=len(GRS_ITEMS))), 1, 5)
    return [int(v) for v in items]
