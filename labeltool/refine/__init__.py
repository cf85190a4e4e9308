"""Mask refinement for the correction UI: click-to-refine and propagation to next frames.

Weight-free by default (GrabCut, DIS optical flow); SAM 2 when a model is configured.
"""

from labeltool.refine.points import GrabCutRefiner, RefineError, Sam2Refiner, grabcut_refine, refine_mask
from labeltool.refine.propagate import (
    MIN_CONFIDENCE,
    Propagated,
    Track,
    flow_propagate,
    left_view_at,
    sam2_propagate,
    track_flow,
    track_sam2,
)

__all__ = [
    "MIN_CONFIDENCE",
    "GrabCutRefiner",
    "Propagated",
    "RefineError",
    "Sam2Refiner",
    "Track",
    "flow_propagate",
    "grabcut_refine",
    "left_view_at",
    "refine_mask",
    "sam2_propagate",
    "track_flow",
    "track_sam2",
]
