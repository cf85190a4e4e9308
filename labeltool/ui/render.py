"""Pixels for the correction UI: overlays, the paint layer and its way back to a mask.

Pure functions over numpy arrays:

- :func:`overlay_rgb` draws both tools' masks as translucent colour with an outline, tips as
  crosshair markers and pending refine clicks as green/red dots on the frame;
- :func:`mask_to_layer` turns one tool's mask into the RGBA paint layer of the ImageEditor
  and :func:`layer_to_mask` turns the edited layer back into a mask (brush adds alpha,
  the eraser removes it);
- :func:`image_signature` fingerprints the editor background so a late paint event can be
  matched to the frame it was painted on.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

TOOL_COLORS: dict[str, tuple[int, int, int]] = {"left": (38, 139, 255), "right": (255, 149, 0)}
TOOL_LETTER = {"left": "L", "right": "R"}
FILL_ALPHA = 0.38
LAYER_ALPHA = 150          # alpha of mask pixels in the paint layer
LAYER_THRESHOLD = 48       # layer alpha at or above this counts as mask
POINT_COLORS = {1: (46, 204, 64), 0: (255, 65, 54)}


class LayerError(ValueError):
    """The edited layer cannot become a mask (the message says how to fix it)."""


def _outline(mask: np.ndarray) -> list[np.ndarray]:
    import cv2

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return list(contours)


def draw_tip(img: np.ndarray, tip_xy: tuple[float, float], color: tuple[int, int, int], *, warn: bool = False) -> None:
    """A crosshair with a white halo at the tip (red ring when the tip is off its mask)."""
    import cv2

    x, y = int(round(tip_xy[0])), int(round(tip_xy[1]))
    for c, t in (((255, 255, 255), 4), (color, 2)):
        cv2.circle(img, (x, y), 7, c, t, cv2.LINE_AA)
        cv2.line(img, (x - 12, y), (x - 4, y), c, t, cv2.LINE_AA)
        cv2.line(img, (x + 4, y), (x + 12, y), c, t, cv2.LINE_AA)
        cv2.line(img, (x, y - 12), (x, y - 4), c, t, cv2.LINE_AA)
        cv2.line(img, (x, y + 4), (x, y + 12), c, t, cv2.LINE_AA)
    if warn:
        cv2.circle(img, (x, y), 14, (255, 40, 40), 2, cv2.LINE_AA)


def _roi(mask: np.ndarray, pad: int = 2) -> tuple[slice, slice] | None:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    h, w = mask.shape
    return (slice(max(rows[0] - pad, 0), min(rows[-1] + pad + 1, h)), slice(max(cols[0] - pad, 0), min(cols[-1] + pad + 1, w)))


def overlay_rgb(
    rgb: np.ndarray,
    masks: Mapping[str, np.ndarray | None],
    tips: Mapping[str, tuple[float, float] | None] | None = None,
    *,
    active_tool: str | None = None,
    points: Sequence[tuple[float, float, int]] = (),
    warn_tools: Sequence[str] = (),
) -> np.ndarray:
    """The frame with coloured masks, outlines, tip markers and refine clicks drawn on it."""
    import cv2

    img = np.array(rgb, dtype=np.uint8, copy=True)
    for tool, mask in masks.items():
        roi = _roi(mask) if mask is not None else None
        if roi is None:
            continue
        active = active_tool is None or tool == active_tool
        alpha = int(256 * (FILL_ALPHA if active else FILL_ALPHA * 0.6))
        sub, m = img[roi], mask[roi]
        color = np.array(TOOL_COLORS[tool], np.uint16)
        sub[m] = ((sub[m].astype(np.uint16) * (256 - alpha) + color * alpha) >> 8).astype(np.uint8)
        contours = _outline(m)
        cv2.drawContours(sub, contours, -1, TOOL_COLORS[tool], 2 if active else 1, cv2.LINE_AA)
    for tool, tip in (tips or {}).items():
        if tip is not None:
            draw_tip(img, tip, TOOL_COLORS[tool], warn=tool in warn_tools)
    for x, y, label in points:
        cv2.circle(img, (int(round(x)), int(round(y))), 6, (255, 255, 255), -1, cv2.LINE_AA)
        cv2.circle(img, (int(round(x)), int(round(y))), 4, POINT_COLORS[1 if label else 0], -1, cv2.LINE_AA)
    return img


def mask_to_layer(mask: np.ndarray, tool: str) -> np.ndarray:
    """``(H, W, 4)`` uint8 RGBA paint layer: the tool colour where the mask is, clear elsewhere."""
    h, w = mask.shape
    layer = np.zeros((h, w, 4), np.uint8)
    layer[mask.astype(bool)] = (*TOOL_COLORS[tool], LAYER_ALPHA)
    return layer


def layer_to_mask(layer: Any, size_hw: tuple[int, int]) -> np.ndarray:
    """The mask painted in an ImageEditor layer (alpha ≥ :data:`LAYER_THRESHOLD`).

    Raises :class:`LayerError` when the layer is not an image of the frame's size.
    """
    arr = np.asarray(layer)
    h, w = size_hw
    if arr.ndim not in (2, 3) or arr.dtype != np.uint8:
        raise LayerError(f"the edited mask is not an image (got shape {arr.shape}, {arr.dtype}); reload the frame")
    if arr.shape[:2] != (h, w):
        raise LayerError(
            f"the edited mask is {arr.shape[1]}x{arr.shape[0]} but the frame is {w}x{h}; "
            "reload the frame and paint again (do not resize or crop the canvas)"
        )
    if arr.ndim == 2:
        return arr >= 128
    if arr.shape[2] == 4:
        return arr[..., 3] >= LAYER_THRESHOLD
    return arr.max(axis=2) >= 128


def editor_layers_to_mask(value: Mapping[str, Any] | None, size_hw: tuple[int, int]) -> np.ndarray:
    """Union of the mask painted in every layer of an ImageEditor value."""
    if not value or not value.get("layers"):
        raise LayerError("the editor sent no paint layer; reload the frame and paint again")
    out = np.zeros(size_hw, bool)
    for layer in value["layers"]:
        out |= layer_to_mask(layer, size_hw)
    return out


def image_signature(rgb: np.ndarray) -> str:
    """Exact fingerprint of an image's RGB pixels."""
    arr = np.ascontiguousarray(np.asarray(rgb)[..., :3], dtype=np.uint8)
    return hashlib.blake2b(arr.tobytes(), digest_size=12).hexdigest()


def image_thumb(rgb: np.ndarray) -> np.ndarray:
    """A 40x30 grey thumbnail used when an exact fingerprint does not match."""
    import cv2

    gray = np.asarray(rgb)[..., :3].astype(np.float32).mean(axis=2)
    return cv2.resize(gray, (40, 30), interpolation=cv2.INTER_AREA)
