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

from dataclasses import dataclass, field
from pathlib import Path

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


@dataclass
class FrameEffort:
    video: str
    index: int
    actions: int = 0
    unmodified: int = 0   # tools accepted with no edit
    tools: int = 0
    seconds: float = 0.0
    ious: list[float] = field(default_factory=list)
    tips: list[float] = field(default_factory=list)
    good: bool = True
    capped: list[str] = field(default_factory=list)  # tools the policy gave up on (MAX_ACTIONS)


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


def simulate_condition(condition: str, db: Path, data: Path, run_len: int) -> list[FrameEffort]:
    """The policy on every bench frame of one condition's store, actions applied by the brush model."""
    from bench.bench_effort import FIRST, TOOLS
    from bench.effort_resident import truth_of
    from bench.effort_sim import simulate_tool
    from labeltool.refine.propagate import flow_propagate
    from labeltool.store import Store
    from labeltool.store.labels import get_label
    from labeltool.store.videos import frame_rgb, list_videos
    from labeltool.synth import load_ground_truth

    store = Store.open(f"sqlite:///{db}")
    try:
        videos = store.read(lambda s: [(v.name, v.width, v.height, [(f.index, f.id, f.source_index) for f in v.frames])
                                       for v in list_videos(s)])
        out = []
        for name, w, h, rows in videos:
            gt = load_ground_truth(data, name)
            run = rows[FIRST:FIRST + run_len]
            carried: dict[tuple[int, str], tuple[np.ndarray, object]] = {}
            for j, (index, frame_id, src) in enumerate(run):
                effort = FrameEffort(name, index)
                for k, tool in enumerate(TOOLS):
                    rec = store.read(lambda s, f=frame_id, t=tool: get_label(s, f, t, 0))
                    mask, tip = (rec.mask, rec.tip_xy) if rec is not None else (np.zeros((h, w), bool), None)
                    mask, tip = carried.get((index, tool), (mask, tip))
                    truth, truth_tip = truth_of(gt, src, k)
                    n, unmodified, judged, final, final_tip = simulate_tool(mask, tip, truth, truth_tip)
                    effort.actions += n
                    effort.unmodified += unmodified
                    effort.tools += 1
                    effort.ious.append(judged.iou)
                    if judged.tip_px is not None:
                        effort.tips.append(judged.tip_px)
                    effort.good &= judged.good
                    if condition == "propagation" and j == 0 and len(run) > 1 and truth.any():
                        rgbs = [store.read(lambda s, f=f: frame_rgb(s, f)) for _i, f, _s in run]
                        for (i2, _f, _s), step in zip(run[1:], flow_propagate(rgbs, final, final_tip)):
                            carried[(i2, tool)] = (step.mask, step.tip_xy)
                        effort.actions += 1  # the Propagate button
                out.append(effort)
        return out
    finally:
        store.close()
