"""The scripted resident: the policy (:mod:`bench.effort_policy`) applied through the page
(:mod:`bench.effort_page`), frame by frame, reading back after every action what the store holds.

The store is only read here (the label the page saved, to decide the next step and the
version the painter must hold before a stroke); every change goes through the browser.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any

import numpy as np

from bench.effort_page import ResidentPage
from bench.effort_policy import MAX_ACTIONS, Absent, Accept, Stroke, TipClick, judge, next_action

TOOLS = ("left", "right")
VERBOSE = bool(os.environ.get("BENCH_EFFORT_VERBOSE"))


class PolicyError(RuntimeError):
    """The policy ran out of actions on a tool (the label would not be good)."""


def truth_of(gt: Any, source_index: int, k: int) -> tuple[np.ndarray, tuple[float, float] | None]:
    """The ground-truth mask of tool ``k`` and its tip (None when hidden or outside the frame)."""
    mask = gt.mask(source_index, k)
    w, h = gt.size_wh
    tip = None
    if gt.visible[source_index, k]:
        u, v = (float(c) for c in gt.tip_xy[source_index, k])
        if 0 <= u < w and 0 <= v < h:
            tip = (u, v)
    return mask, tip


class Resident:
    """Works frames of one served store through ``page``; ``store`` is a read-only view of it."""

    def __init__(self, page: ResidentPage, store: Any, gt: dict[str, Any]) -> None:
        self.page, self.store, self.gt = page, store, gt
        self.log: list[tuple[str, int, str, str]] = []  # (video, frame, tool, action kind)

    def stored(self, frame_id: int, tool: str) -> tuple[np.ndarray, tuple[float, float] | None, str, int]:
        """``(mask, tip_xy, status, version)`` of the lane-0 label (an empty mask when none is stored)."""
        from labeltool.store.labels import get_label

        rec = self.store.read(lambda s: get_label(s, frame_id, tool, 0))
        if rec is None:
            w, h = self.page_size
            return np.zeros((h, w), bool), None, "none", 0
        return rec.mask, rec.tip_xy, rec.status.value, rec.version

    @property
    def page_size(self) -> tuple[int, int]:
        from bench.effort_page import SIZE_WH

        return SIZE_WH

    def act(self, frame_id: int, tool: str, action: Any) -> None:
        p = self.page
        if isinstance(action, Accept):
            p.accept()
        elif isinstance(action, Absent):
            p.absent()
        elif isinstance(action, TipClick):
            p.click_tip(action.xy)
        elif isinstance(action, Stroke):
            p.stroke(list(action.points_xy), action.size, eraser=action.eraser, version=self.stored(frame_id, tool)[3])
        else:
            raise TypeError(action)

    def work_tool(self, video: str, index: int, frame_id: int, source_index: int, tool: str) -> tuple[int, bool]:
        """Policy steps on one tool until it is accepted; returns (actions, accepted with no edit)."""
        truth, truth_tip = truth_of(self.gt[video], source_index, TOOLS.index(tool))
        self.page.select_tool(tool)
        actions = 0
        while actions < MAX_ACTIONS:
            mask, tip, status, version = self.stored(frame_id, tool)
            action = next_action(tool, mask, tip, truth, truth_tip)
            if VERBOSE:
                iou = judge(mask, tip, truth, truth_tip).iou
                print(f"    {video}:{index} {tool} v{version} {status} IoU {iou:.3f} -> {action.kind} "
                      f"{getattr(action, 'size', '')}", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            self.act(frame_id, tool, action)
            if VERBOSE:
                print(f"      {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
            actions += 1
            self.log.append((video, index, tool, action.kind))
            if isinstance(action, Accept):
                after = self.stored(frame_id, tool)
                if after[2] not in ("accepted", "absent"):
                    raise PolicyError(f"{video} frame {index} {tool}: Accept left status {after[2]!r}")
                return actions, actions == 1
        raise PolicyError(f"{video} frame {index} {tool}: not good after {MAX_ACTIONS} actions")

    def work_frame(self, video: str, index: int, frame_id: int, source_index: int, effort: Any) -> None:
        t0 = time.perf_counter()
        self.page.goto(index)
        for tool in TOOLS:
            try:
                n, unmodified = self.work_tool(video, index, frame_id, source_index, tool)
            except PolicyError as exc:  # counted as spent, and the frame fails the thresholds
                print(f"  {exc}", file=sys.stderr, flush=True)
                n, unmodified = MAX_ACTIONS, False
                effort.capped.append(tool)
            effort.actions += n
            effort.unmodified += unmodified
            effort.tools += 1
        effort.seconds += time.perf_counter() - t0

    def propagate(self, video: str, index: int, source_index: int, n_frames: int, effort: Any) -> None:
        """Propagate each tool present in the frame to the next ``n_frames`` (one action each)."""
        t0 = time.perf_counter()
        for k, tool in enumerate(TOOLS):
            if truth_of(self.gt[video], source_index, k)[0].any():
                self.page.select_tool(tool)
                self.page.propagate(n_frames)
                effort.actions += 1
                self.log.append((video, index, tool, "propagate"))
        effort.seconds += time.perf_counter() - t0

    def final(self, video: str, frame_id: int, source_index: int) -> list[Any]:
        """The policy's judgement of what the store holds for each tool."""
        out = []
        for k, tool in enumerate(TOOLS):
            mask, tip, _status, _v = self.stored(frame_id, tool)
            truth, truth_tip = truth_of(self.gt[video], source_index, k)
            out.append(judge(mask, tip, truth, truth_tip))
        return out
