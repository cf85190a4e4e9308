"""Depth backends: a registry of names → builders (one module per backend).

``build_depth(name, model=..., gt_dir=..., device=...)`` returns either a map backend
(:class:`DepthBackend`: frames → depth maps, cached in the store) or the ``gt-tip`` point
oracle. Adding a backend is one module plus one line in :data:`BACKENDS`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from labeltool.track3d.depth.base import DepthBackend, DepthError, FrameRef


def _gt(model: str | None, gt_dir: Path | None, **_: Any):
    from labeltool.track3d.depth.gt import GroundTruthSet, GtDepth

    return GtDepth(GroundTruthSet(_need_gt_dir(gt_dir, "gt")))


def _gt_tip(model: str | None, gt_dir: Path | None, **_: Any):
    from labeltool.track3d.depth.gt import GroundTruthSet, GtTipDepth

    return GtTipDepth(GroundTruthSet(_need_gt_dir(gt_dir, "gt-tip")))


def _depth_anything(model: str | None, gt_dir: Path | None, **kw: Any):
    from labeltool.track3d.depth.hf import DepthAnything

    return DepthAnything(model, **kw)


def _metric3d(model: str | None, gt_dir: Path | None, **kw: Any):
    from labeltool.track3d.depth.metric3d import Metric3D

    return Metric3D(model, **kw)


BACKENDS: dict[str, Callable[..., Any]] = {
    "gt": _gt,
    "gt-tip": _gt_tip,
    "depth-anything": _depth_anything,
    "metric3d": _metric3d,
}


def _need_gt_dir(gt_dir: Path | None, name: str) -> Path:
    if gt_dir is None:
        raise DepthError(f"--depth {name} reads the synthetic ground truth; pass --gt-dir DATASET_DIR")
    return Path(gt_dir)


def build_depth(
    name: str, *, model: str | None = None, gt_dir: Path | None = None,
    device: str | None = None, batch_size: int | None = None,
):  # DepthBackend or GtTipDepth
    """Build the backend registered as ``name``."""
    if name not in BACKENDS:
        raise DepthError(f"unknown depth backend {name!r}; choose one of {', '.join(BACKENDS)}")
    kwargs: dict[str, Any] = {}
    if name in ("depth-anything", "metric3d"):
        kwargs = {"device": device, "batch_size": batch_size}
    return BACKENDS[name](model, gt_dir, **kwargs)


__all__ = ["BACKENDS", "DepthBackend", "DepthError", "FrameRef", "build_depth"]
