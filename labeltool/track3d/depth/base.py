"""What a depth backend is: frames in, ``(H, W)`` float32 depth maps out.

A backend is built once (weights loaded) and then called on batches of frames. Each
declares whether its output is metric camera depth in metres (``metric``; pinhole mode
needs that) and a ``cache_key`` naming the model, under which its maps are kept in the
store's ``depth_cache`` table so an evaluation never recomputes them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from labeltool.track3d.camera import Intrinsics
from labeltool.track3d.errors import EvaluationError


class DepthError(EvaluationError):
    """A depth backend cannot be built or run; the message says how to fix it."""


@dataclass(frozen=True)
class FrameRef:
    """One stored frame as a backend sees it."""

    frame_id: int
    video: str           # Video.name, e.g. "Suturing_B001"
    index: int           # stored frame index
    source_index: int    # native frame index (ground-truth arrays are indexed by it)
    size_wh: tuple[int, int]
    intrinsics: Intrinsics | None = None


class DepthBackend(ABC):
    """Base class: subclasses set the attributes and implement :meth:`predict`."""

    name: str = ""
    cache_key: str = ""
    metric: bool = False        # True: camera z in metres; False: relative (any unit)
    needs_rgb: bool = True      # False: predict() ignores the images (ground truth)
    cacheable: bool = True      # False: cheap to recompute, never written to depth_cache
    cache_scale: float = 0.5    # maps are cached at this fraction of the frame size
    batch_size: int = 4
    description: str = ""

    @abstractmethod
    def predict(self, frames: list[FrameRef], rgbs: list[np.ndarray | None]) -> list[np.ndarray]:
        """Depth maps ``(H, W)`` float32 at each frame's ``size_wh`` (``rgbs`` are RGB uint8)."""

    def postscale(self, frame: FrameRef) -> float:
        """Factor applied to cached values when read (1.0 unless the cache is canonical)."""
        return 1.0


def check_map(depth: np.ndarray, frame: FrameRef, backend: str) -> np.ndarray:
    """Validate one predicted map: 2-D, the frame's size, finite where defined."""
    d = np.asarray(depth, dtype=np.float32)
    w, h = frame.size_wh
    if d.shape != (h, w):
        raise DepthError(f"{backend} returned a {d.shape} depth map for a {w}x{h} frame of {frame.video}")
    if not np.any(np.isfinite(d)):
        raise DepthError(f"{backend} returned no finite depth for frame {frame.index} of {frame.video}")
    return d
