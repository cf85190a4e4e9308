"""Tip pixel + depth → camera coordinates, and where pinhole intrinsics come from.

Two camera models:

- ``paper``: ``Xc = [u, v, depth]``, the tip pixel concatenated with the depth value, as
  the paper does; any depth unit works because the fit's general 3×3 ``R`` absorbs it.
- ``pinhole``: back-projection ``Xc = [(u - cx) z / fx, (v - cy) z / fy, z]`` with the
  intrinsics of the stored frame and a *metric* camera depth ``z`` in metres.

Pixels follow the synthetic camera's convention: ``(u, v)`` = (column, row) with pixel
centres at integer coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from labeltool.track3d.errors import EvaluationError

CAMERA_MODES: tuple[str, ...] = ("paper", "pinhole")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics ``fx, fy, cx, cy`` in pixels of an image of ``size_wh``."""

    fx: float
    fy: float
    cx: float
    cy: float
    size_wh: tuple[int, int]
    source: str = ""

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(v) for v in vals) or self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"intrinsics need finite fx, fy > 0 and cx, cy; got {vals}")
        w, h = (int(s) for s in self.size_wh)
        if w <= 0 or h <= 0:
            raise ValueError(f"intrinsics size_wh must be positive, got {self.size_wh}")
        object.__setattr__(self, "size_wh", (w, h))

    def scaled(self, size_wh: tuple[int, int]) -> Intrinsics:
        """The same camera for the image resized to ``size_wh`` (pixel-centre convention)."""
        w, h = (int(s) for s in size_wh)
        if (w, h) == self.size_wh:
            return self
        sx, sy = w / self.size_wh[0], h / self.size_wh[1]
        return Intrinsics(
            fx=self.fx * sx, fy=self.fy * sy, cx=(self.cx + 0.5) * sx - 0.5,
            cy=(self.cy + 0.5) * sy - 0.5, size_wh=(w, h), source=self.source,
        )

    def to_json(self) -> dict[str, Any]:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "size_wh": list(self.size_wh), "source": self.source}


def parse_intrinsics(text: str, size_wh: tuple[int, int]) -> Intrinsics:
    """``"fx,fy,cx,cy"`` (pixels of the stored frames, ``size_wh``) → :class:`Intrinsics`."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) != 4:
        raise EvaluationError(f"--intrinsics {text!r} is not fx,fy,cx,cy (four numbers), e.g. 700,700,319.5,239.5")
    try:
        return Intrinsics(*vals, size_wh=size_wh, source="--intrinsics")
    except ValueError as exc:
        raise EvaluationError(f"--intrinsics {text!r}: {exc}") from None


def intrinsics_from_video_json(
    camera: dict[str, Any] | None, *, native_size_wh: tuple[int, int], size_wh: tuple[int, int]
) -> Intrinsics | None:
    """``Video.camera`` (``fx, fy, cx, cy`` [+ ``size_wh``]) scaled to the stored frames.

    Without ``size_wh`` the values are taken to be in native-video pixels. Returns ``None``
    when the video has no camera or it lacks any of the four values.
    """
    if not camera or any(camera.get(k) is None for k in ("fx", "fy", "cx", "cy")):
        return None
    base = tuple(camera.get("size_wh") or native_size_wh)
    intr = Intrinsics(
        fx=float(camera["fx"]), fy=float(camera["fy"]), cx=float(camera["cx"]), cy=float(camera["cy"]),
        size_wh=(int(base[0]), int(base[1])), source="Video.camera",
    )
    return intr.scaled(size_wh)


def paper_xyz(tip_xy: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Paper mode: ``(..., 2)`` tip pixels and ``(...)`` depths → ``(..., 3)`` ``[u, v, d]``."""
    uv = np.asarray(tip_xy, dtype=np.float64)
    d = np.asarray(depth, dtype=np.float64)
    if uv.shape[-1] != 2 or uv.shape[:-1] != d.shape:
        raise ValueError(f"tip_xy (..., 2) and depth (...) must match, got {uv.shape} and {d.shape}")
    return np.concatenate([uv, d[..., None]], axis=-1)


def pinhole_xyz(tip_xy: np.ndarray, depth_z: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Pinhole mode: back-project ``(..., 2)`` pixels at camera depth ``(...)`` metres."""
    uv = np.asarray(tip_xy, dtype=np.float64)
    z = np.asarray(depth_z, dtype=np.float64)
    if uv.shape[-1] != 2 or uv.shape[:-1] != z.shape:
        raise ValueError(f"tip_xy (..., 2) and depth_z (...) must match, got {uv.shape} and {z.shape}")
    x = (uv[..., 0] - intrinsics.cx) * z / intrinsics.fx
    y = (uv[..., 1] - intrinsics.cy) * z / intrinsics.fy
    return np.stack([x, y, z], axis=-1)


def camera_xyz(
    mode: str, tip_xy: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics | None
) -> np.ndarray:
    """Dispatch on the camera mode (``paper`` or ``pinhole``)."""
    if mode == "paper":
        return paper_xyz(tip_xy, depth)
    if mode == "pinhole":
        if intrinsics is None:
            raise ValueError("pinhole mode needs intrinsics; pass --intrinsics fx,fy,cx,cy")
        return pinhole_xyz(tip_xy, depth, intrinsics)
    raise ValueError(f"camera mode must be one of {CAMERA_MODES}, got {mode!r}")
