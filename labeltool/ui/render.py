"""Pixels for the correction UI: overlays, the paint layer and its way back to a mask.

Pure functions over numpy arrays:

- :func:`overlay_rgb` draws both tools' masks as translucent colour (at the page's opacity, or
  outlines only) with an outline, tips as crosshair markers (a dashed ring for an occluded tool)
  and pending refine clicks as green/red dots on the frame;
- :func:`mask_to_layer` turns one tool's mask into the RGBA image the painter loads
  (``static/painter.js``; its alpha is the mask).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

TOOL_COLORS: dict[str, tuple[int, int, int]] = {"left": (38, 139, 255), "right": (255, 149, 0)}
TOOL_LETTER = {"left": "L", "right": "R"}
FILL_ALPHA = 0.38
LAYER_ALPHA = 255          # alpha of mask pixels in the painter's mask image (0 elsewhere)
POINT_COLORS = {1: (46, 204, 64), 0: (255, 65, 54)}


def _outline(mask: np.ndarray) -> list[np.ndarray]:
    import cv2

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return list(contours)


def draw_tip(img: np.ndarray, tip_xy: tuple[float, float], color: tuple[int, int, int], *, warn: bool = False,
             occluded: bool = False) -> None:
    """A crosshair with a white halo at the tip (red ring when the tip is off its mask, a dotted
    ring when the tool is occluded: the tip is where it would be, hidden)."""
    import cv2

    x, y = int(round(tip_xy[0])), int(round(tip_xy[1]))
    if occluded:
        for a in range(0, 360, 30):
            cv2.ellipse(img, (x, y), (16, 16), 0, a, a + 15, (255, 255, 255), 2, cv2.LINE_AA)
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
    fill_alpha: float = FILL_ALPHA,
    contour_only: bool = False,
    occluded_tools: Sequence[str] = (),
) -> np.ndarray:
    """The frame with coloured masks (fill at ``fill_alpha``, none with ``contour_only``), outlines,
    tip markers and refine clicks drawn on it."""
    import cv2

    img = np.array(rgb, dtype=np.uint8, copy=True)
    for tool, mask in masks.items():
        roi = _roi(mask) if mask is not None else None
        if roi is None:
            continue
        active = active_tool is None or tool == active_tool
        alpha = 0 if contour_only else int(256 * min(max(fill_alpha, 0.0), 1.0) * (1.0 if active else 0.6))
        sub, m = img[roi], mask[roi]
        if alpha:
            color = np.array(TOOL_COLORS[tool], np.uint16)
            sub[m] = ((sub[m].astype(np.uint16) * (256 - alpha) + color * alpha) >> 8).astype(np.uint8)
        contours = _outline(m)
        cv2.drawContours(sub, contours, -1, TOOL_COLORS[tool], 2 if active else 1, cv2.LINE_AA)
    for tool, tip in (tips or {}).items():
        if tip is not None:
            draw_tip(img, tip, TOOL_COLORS[tool], warn=tool in warn_tools, occluded=tool in occluded_tools)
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
