"""The same policy without the browser: each action applied by the brush model (``bench effort --sim``).

Through the page an action costs 0.2 s (a key) to 40 s (a stroke: the editor, the canvas
check and the save, on a loaded 2-core machine), so the browser run covers few frames. This
applies the identical policy (:mod:`bench.effort_policy`) to many frames, with each action's
outcome predicted rather than observed: Accept and Absent as the store does them, a tip
click puts the tip on the clicked pixel, a stroke paints or erases
:func:`~bench.effort_policy.stroke_pixels` (the brush model measured on the editor). The
browser run checks the model where it overlaps (same policy, same frames: the action counts
agree when the editor paints what the model predicts).
"""

from __future__ import annotations

import numpy as np

from bench.effort_policy import (
    MAX_ACTIONS,
    Absent,
    Accept,
    Stroke,
    TipClick,
    judge,
    next_action,
    stroke_pixels,
)


def simulate_tool(mask: np.ndarray, tip_xy, truth: np.ndarray, truth_tip) -> tuple[int, bool, object, np.ndarray, object]:
    """``(actions, accepted with no edit, judgement, final mask, final tip)`` for one tool."""
    mask, truth = mask.astype(bool).copy(), truth.astype(bool)
    tip = tip_xy
    for n in range(1, MAX_ACTIONS + 1):
        action = next_action("tool", mask, tip, truth, truth_tip)
        if isinstance(action, Accept):
            return n, n == 1, judge(mask, tip, truth, truth_tip), mask, tip
        if isinstance(action, Absent):
            mask[:] = False
            tip = None
        elif isinstance(action, TipClick):
            tip = (float(action.xy[0]), float(action.xy[1]))
        elif isinstance(action, Stroke):
            box, painted = stroke_pixels(mask.shape, action.points_xy, action.size)
            mask[box] = mask[box] & ~painted if action.eraser else mask[box] | painted
    return MAX_ACTIONS, False, judge(mask, tip, truth, truth_tip), mask, tip
