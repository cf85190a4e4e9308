"""What every proposer is: built once from options, then fed each video's frames in order.

A proposer turns ``(frame_index, rgb)`` pairs (``(H, W, 3)`` uint8 RGB at the stored size)
into ``{tool: LabelRecord}`` for both tools of every frame. It may keep temporal state
(previous masks) between frames of one video; :meth:`Proposer.start_video` resets it and,
when a run resumes part-way, hands over the labels of the frame before the resume point.

A proposer that models what is static in a video (a bench-top camera does not move) sets
:attr:`Proposer.video_sample_size`: before the first frame of each video the runner calls
:meth:`Proposer.prepare_video` with that many stored frames spread evenly over the *whole*
video (:func:`sample_indices`), whichever frames this run still has to do, so a resumed run
or another worker sees the same model and gives the same output.

The per-frame flags the sampler reads are filled in here, the same way for every proposer
(:func:`temporal_flags`): ``tool_missing``, ``iou_prev`` and ``tip_jump_px``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from labeltool.masks import mask_iou
from labeltool.record import TOOLS, LabelRecord

Frames = Iterable[tuple[int, np.ndarray]]
FrameLabels = dict[str, LabelRecord]


@dataclass(frozen=True)
class VideoInfo:
    """The video a proposer is about to see."""

    video_id: int
    name: str
    size_wh: tuple[int, int]
    fps: float
    frame_count: int


@dataclass
class ToolResult:
    """A proposer's raw answer for one tool in one frame (before flags are added)."""

    mask: np.ndarray | None  # (H, W) bool, None or empty = tool missing
    tip_xy: tuple[float, float] | None = None
    score: float = 0.0
    flags: dict[str, Any] = field(default_factory=dict)

    @property
    def missing(self) -> bool:
        return self.mask is None or not self.mask.any()


def sample_indices(frame_count: int, size: int) -> list[int]:
    """``size`` frame indices spread evenly over ``0..frame_count-1`` (all when fewer)."""
    if frame_count <= 0 or size <= 0:
        return []
    if frame_count <= size:
        return list(range(frame_count))
    if size == 1:
        return [0]
    return sorted({int(round(i * (frame_count - 1) / (size - 1))) for i in range(size)})


def batched(frames: Frames, size: int) -> Iterator[list[tuple[int, np.ndarray]]]:
    """``frames`` in lists of at most ``size`` (the last one may be shorter)."""
    batch: list[tuple[int, np.ndarray]] = []
    for item in frames:
        batch.append(item)
        if len(batch) >= size:
            yield batch
            batch = []
    if batch:
        yield batch


def _clip_tip(tip_xy: tuple[float, float] | None, size_hw: tuple[int, int]) -> tuple[float, float] | None:
    if tip_xy is None:
        return None
    h, w = size_hw
    x = min(max(float(tip_xy[0]), 0.0), np.nextafter(w, 0))
    y = min(max(float(tip_xy[1]), 0.0), np.nextafter(h, 0))
    return (float(x), float(y))


def temporal_flags(
    current: ToolResult, previous_mask: np.ndarray | None, previous_tip: tuple[float, float] | None, *, first: bool
) -> dict[str, Any]:
    """``tool_missing``, ``iou_prev`` and ``tip_jump_px`` for one tool.

    ``iou_prev`` is null on a video's first frame and when the tool is missing in both
    frames, 0.0 when it is missing in exactly one of them, otherwise the mask IoU.
    ``tip_jump_px`` is the tip's distance to the previous frame's tip, null without both.
    """
    missing = current.missing
    prev_missing = previous_mask is None or not previous_mask.any()
    if first or (missing and prev_missing):
        iou = None
    elif missing or prev_missing:
        iou = 0.0
    else:
        iou = round(mask_iou(current.mask, previous_mask), 4)
    jump = None
    if not first and current.tip_xy is not None and previous_tip is not None and not missing:
        jump = round(float(np.hypot(current.tip_xy[0] - previous_tip[0], current.tip_xy[1] - previous_tip[1])), 2)
    return {"tool_missing": bool(missing), "iou_prev": iou, "tip_jump_px": jump}


class Proposer(ABC):
    """Base class: options in, ``{tool: LabelRecord}`` per frame out.

    Subclasses set :attr:`name` and :attr:`version` (bump it when the output for the same
    options changes, so a rerun does not silently continue an older run), load models in
    :meth:`build`, and implement :meth:`propose_tools` (one frame → ``ToolResult`` per
    tool) or override :meth:`propose` for batched work.
    """

    name: ClassVar[str] = ""
    version: ClassVar[int] = 1
    video_sample_size: ClassVar[int] = 0  # frames of each video handed to prepare_video (0: none)

    def __init__(self, **options: Any) -> None:
        self.options = options
        self.video: VideoInfo | None = None
        self._prev: dict[str, tuple[np.ndarray | None, tuple[float, float] | None]] = {}
        self._first = True

    # -- building -------------------------------------------------------------------------
    @classmethod
    def build(cls, **options: Any) -> Proposer:
        """Validate options and load whatever the proposer needs (models, weights)."""
        return cls(**options)

    @property
    def model_ids(self) -> dict[str, Any]:
        """``{role: {"id": ..., "revision": ...}}`` of the models in use."""
        return {}

    @property
    def prompt(self) -> str | None:
        return None

    @property
    def params(self) -> dict[str, Any]:
        """JSON-safe options that determine the output (part of the run identity)."""
        return {"version": self.version, **{k: v for k, v in sorted(self.options.items()) if _jsonable(v)}}

    def check_videos(self, videos: list[VideoInfo]) -> None:
        """Refuse videos this proposer cannot work on (raise before a run opens); default: any."""
        return None

    # -- per video ------------------------------------------------------------------------
    def prepare_video(self, video: VideoInfo, sample: list[tuple[int, np.ndarray]]) -> None:
        """Look at ``sample`` (``(index, rgb)`` spread over the whole video) before its frames
        are fed; called once per video when :attr:`video_sample_size` is set (default: nothing)."""
        return None

    def start_video(self, video: VideoInfo, previous: FrameLabels | None = None) -> None:
        """Reset temporal state; ``previous`` = labels of the frame before the first one fed."""
        self.video = video
        self._prev = {}
        self._first = previous is None
        for tool, rec in (previous or {}).items():
            self._prev[tool] = (None if rec.is_empty else rec.mask, rec.tip_xy)
        self.reset_state(previous)

    def reset_state(self, previous: FrameLabels | None) -> None:  # noqa: B027 - an optional hook
        """Hook for subclasses with their own temporal state (a no-op by default)."""

    def propose(self, frames: Frames) -> Iterator[tuple[int, FrameLabels]]:
        """Yield ``(frame_index, {tool: LabelRecord})`` for every frame, in order."""
        for index, rgb in frames:
            yield index, self.finish_frame(self.propose_tools(index, rgb), rgb.shape[:2])

    @abstractmethod
    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        """One frame's raw result per tool (mask and tip); :meth:`propose` adds flags and scores."""

    def previous(self, tool: str) -> tuple[np.ndarray | None, tuple[float, float] | None]:
        """The previous frame's ``(mask or None, tip or None)`` of a tool."""
        return self._prev.get(tool, (None, None))

    def finish_frame(self, results: dict[str, ToolResult], size_hw: tuple[int, int]) -> FrameLabels:
        """Turn one frame's tool results into records with flags; advance temporal state."""
        out: FrameLabels = {}
        for tool in TOOLS:
            res = results.get(tool) or ToolResult(mask=None)
            if res.mask is not None and res.mask.shape != tuple(size_hw):
                raise ValueError(f"{self.name}: {tool} mask is {res.mask.shape}, frame is {tuple(size_hw)}")
            res.tip_xy = None if res.missing else _clip_tip(res.tip_xy, size_hw)
            prev_mask, prev_tip = self.previous(tool)
            flags = {**res.flags, **temporal_flags(res, prev_mask, prev_tip, first=self._first)}
            score = float(min(max(res.score, 0.0), 1.0))
            if res.missing:
                out[tool] = LabelRecord.absent(tool=tool, size_hw=tuple(size_hw), score=score, source=self.name, flags=flags)
                self._prev[tool] = (None, None)
            else:
                out[tool] = LabelRecord.from_mask(res.mask, tool=tool, tip_xy=res.tip_xy, visible=True,
                                                  score=score, source=self.name, flags=flags)
                self._prev[tool] = (res.mask, res.tip_xy)
        self._first = False
        return out


def _jsonable(value: Any) -> bool:
    return value is None or isinstance(value, (bool, int, float, str)) or (
        isinstance(value, (list, tuple)) and all(_jsonable(v) for v in value)
    )
