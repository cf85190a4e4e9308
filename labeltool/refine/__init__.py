"""Mask refinement for the correction UI: click-to-refine and propagation to next frames.

Weight-free by default (GrabCut, DIS optical flow); SAM 2 when a model is configured.
"""

from labeltool.refine.points import GrabCutRefiner, RefineError, Sam2Refiner, grabcut_refine, refine_mask
from labeltool.refine.propagate import Propagated, flow_propagate, left_view_at, sam2_propagate

__all__ = [
    "GrabCutRefiner",
    "Propagated",
    "RefineError",
    "Sam2Refiner",
    "flow_propagate",
    "grabcut_refine",
    "left_view_at",
    "refine_mask",
    "sam2_propagate",
]
