"""The shared per-frame flags and the registry (pure, no store)."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.propose.base import Proposer, ToolResult, VideoInfo, temporal_flags
from labeltool.propose.registry import PROPOSERS, proposer_class

BOX = np.zeros((48, 64), bool)
BOX[10:20, 10:30] = True
SHIFTED = np.roll(BOX, 5, axis=1)
EMPTY = np.zeros((48, 64), bool)


@pytest.mark.parametrize(
    "mask, tip, prev_mask, prev_tip, first, expect",
    [
        # first frame of a video: nothing to compare with
        (BOX, (29.0, 15.0), None, None, True, {"tool_missing": False, "iou_prev": None, "tip_jump_px": None}),
        # same mask, tip moved 3-4-5
        (BOX, (29.0, 15.0), BOX, (26.0, 11.0), False, {"tool_missing": False, "iou_prev": 1.0, "tip_jump_px": 5.0}),
        # shifted by a quarter of its width
        (SHIFTED, (34.0, 15.0), BOX, (29.0, 15.0), False, {"tool_missing": False, "iou_prev": 0.6, "tip_jump_px": 5.0}),
        # the tool disappears: missing, IoU 0, no jump
        (EMPTY, None, BOX, (29.0, 15.0), False, {"tool_missing": True, "iou_prev": 0.0, "tip_jump_px": None}),
        # missing in both frames: no IoU either
        (None, None, None, None, False, {"tool_missing": True, "iou_prev": None, "tip_jump_px": None}),
    ],
)
def test_temporal_flags(mask, tip, prev_mask, prev_tip, first, expect):
    assert temporal_flags(ToolResult(mask=mask, tip_xy=tip), prev_mask, prev_tip, first=first) == expect


class _Fixed(Proposer):
    """A proposer answering one fixed mask for the left tool (and nothing for the right)."""

    name = "fixed"

    def propose_tools(self, index, rgb):
        return {"left": ToolResult(mask=BOX, tip_xy=(80.0, -3.0), score=1.7)}


def test_finish_frame_makes_both_records_with_flags():
    p = _Fixed()
    p.start_video(VideoInfo(video_id=1, name="v", size_wh=(64, 48), fps=15.0, frame_count=2))
    frames = [(i, np.zeros((48, 64, 3), np.uint8)) for i in range(2)]
    (_, a), (_, b) = list(p.propose(frames))
    assert set(a) == {"left", "right"}
    assert a["left"].tip_xy == (np.nextafter(64, 0), 0.0) and a["left"].score == 1.0  # clipped into the frame / [0, 1]
    assert a["right"].is_empty and not a["right"].visible and a["right"].flags["tool_missing"]
    assert a["left"].source == "fixed" and b["left"].flags["iou_prev"] == 1.0


def test_every_registered_proposer_imports():
    for name in PROPOSERS:
        assert proposer_class(name).name == name
