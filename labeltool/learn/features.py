"""What the network sees: frames at the work size, position channels, the video's background.

Pure numpy / OpenCV, shared by training and inference so both build the same input.

- **Work size** ``work_wh`` (320x240 by default): frames are resized with ``INTER_AREA``;
  masks come back to the stored size by resizing class probabilities bilinearly.
- **Position**: two channels, x and y of the pixel in ``[-1, 1]`` in the work image. With
  a horizontal flip the channels stay (they say where a pixel *is*), the image and the
  left/right labels flip; so the network learns that the left tool is the one on the left.
- **Loss weights** (:func:`loss_weights`): every pixel counts 1, a tool pixel
  ``tool_weight`` and a pixel within ``tip_radius_px`` of a curated tip ``tip_weight`` more:
  the distal wrist and jaws are a few percent of a tool's pixels but decide where its tip
  is, and they are what a model trained on a few frames misses first on videos it never saw.
- **Background** (optional): a static bench camera sees the same pad in every frame, the
  tools move. The per-pixel temporal median of a video's frames (sampled evenly, at the work
  size) is that background; the channel is the absolute difference of the frame to it, in
  ``[0, 1]`` (mean over RGB, scaled by 1/64, clipped). Computed per video, from its stored
  frames, before any augmentation.
"""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

DEFAULT_WORK_WH = (320, 240)
BACKGROUND_FRAMES = 31  # frames sampled evenly over a video for its median background
BACKGROUND_SCALE = 64.0


def to_work(rgb: np.ndarray, work_wh: tuple[int, int]) -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB at the stored size → the same at ``work_wh``."""
    if (rgb.shape[1], rgb.shape[0]) == tuple(work_wh):
        return rgb
    return cv2.resize(rgb, tuple(work_wh), interpolation=cv2.INTER_AREA)


def coverage(masks: dict[str, np.ndarray | None], work_wh: tuple[int, int]) -> np.ndarray:
    """``{tool: (H, W) bool}`` at the stored size → ``(h, w, 2)`` float32: the share of each
    work-size pixel's area that the left and the right tool cover (area resampling)."""
    w, h = work_wh
    cover = np.zeros((h, w, 2), np.float32)
    for k, tool in enumerate(("left", "right")):
        m = masks.get(tool)
        if m is not None and m.any():
            cover[..., k] = cv2.resize(m.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    return cover


def soft_targets(cover: np.ndarray) -> np.ndarray:
    """``(h, w, 2)`` tool coverage → ``(3, h, w)`` float32 class probabilities (background,
    left, right) summing to one: where both tools claim more than the whole pixel, their
    shares are scaled down to fill it."""
    total = cover.sum(axis=2, keepdims=True)
    tools = cover / np.maximum(total, 1.0)
    return np.concatenate([1.0 - tools.sum(axis=2, keepdims=True), tools], axis=2).transpose(2, 0, 1)


def label_map(masks: dict[str, np.ndarray | None], work_wh: tuple[int, int],
              cover: np.ndarray | None = None) -> np.ndarray:
    """``{tool: (H, W) bool}`` at the stored size → ``(h, w)`` uint8 class map at ``work_wh``.

    0 background, 1 left, 2 right; a pixel is a tool where at least half of its area is
    (:func:`coverage`, then thresholded). Where both tools claim a pixel, the one with more
    coverage wins. ``cover``: the :func:`coverage` already computed.
    """
    w, h = work_wh
    out = np.zeros((h, w), np.uint8)
    cover = (coverage(masks, work_wh) if cover is None else cover).transpose(2, 0, 1)
    best = cover.argmax(0)
    on = cover.max(0) >= 0.5
    out[on] = best[on].astype(np.uint8) + 1
    return out


def work_xy(xy: tuple[float, float], size_wh: tuple[int, int], work_wh: tuple[int, int]) -> tuple[float, float]:
    """A stored-size pixel position (pixel centres) at the work size."""
    return ((xy[0] + 0.5) * work_wh[0] / size_wh[0] - 0.5, (xy[1] + 0.5) * work_wh[1] / size_wh[1] - 0.5)


def loss_weights(labels: np.ndarray, tips_xy: Iterable[tuple[float, float] | None], *, tool_weight: float,
                 tip_weight: float, tip_radius_px: float) -> np.ndarray:
    """``(h, w)`` float32 per-pixel loss weights of a work-size class map (see the module docstring).

    ``tips_xy`` are work-size tip positions (``None`` for a tool without a visible tip).
    """
    weight = np.where(labels > 0, np.float32(tool_weight), np.float32(1.0)).astype(np.float32)
    if tip_weight > 0:
        h, w = labels.shape
        ys, xs = np.arange(h, dtype=np.float32)[:, None], np.arange(w, dtype=np.float32)[None, :]
        for tip in tips_xy:
            if tip is not None:
                weight += np.float32(tip_weight) * (((xs - tip[0]) ** 2 + (ys - tip[1]) ** 2) <= tip_radius_px ** 2)
    return weight


def median_background(frames_work: Iterable[np.ndarray]) -> np.ndarray:
    """Per-pixel temporal median ``(h, w, 3)`` uint8 of work-size RGB frames."""
    stack = np.stack(list(frames_work))
    if stack.ndim != 4 or stack.shape[0] == 0:
        raise ValueError("the background needs at least one (h, w, 3) frame")
    return np.median(stack, axis=0).astype(np.uint8)


def background_indices(frame_count: int, n: int = BACKGROUND_FRAMES) -> list[int]:
    """Frame indices sampled evenly over a video (all of them when it is short)."""
    if frame_count <= n:
        return list(range(frame_count))
    return sorted({int(round(i)) for i in np.linspace(0, frame_count - 1, n)})


def background_difference(rgb_work: np.ndarray, background: np.ndarray) -> np.ndarray:
    """``(h, w)`` float32 in ``[0, 1]``: mean absolute RGB difference to the background."""
    diff = cv2.absdiff(rgb_work, background).astype(np.float32).mean(axis=2)
    return np.clip(diff / BACKGROUND_SCALE, 0.0, 1.0)


def position_channels(work_wh: tuple[int, int]) -> np.ndarray:
    """``(2, h, w)`` float32: x and y in ``[-1, 1]`` (pixel centres)."""
    w, h = work_wh
    xs = (np.arange(w, dtype=np.float32) + 0.5) / w * 2.0 - 1.0
    ys = (np.arange(h, dtype=np.float32) + 0.5) / h * 2.0 - 1.0
    return np.stack([np.broadcast_to(xs[None, :], (h, w)), np.broadcast_to(ys[:, None], (h, w))])


def input_array(rgb_work: np.ndarray, bg_diff: np.ndarray | None) -> np.ndarray:
    """``(C, h, w)`` float32 network input: RGB in ``[-1, 1]``, x, y, then the background channel."""
    h, w = rgb_work.shape[:2]
    rgb = rgb_work.astype(np.float32).transpose(2, 0, 1) / 127.5 - 1.0
    parts = [rgb, position_channels((w, h))]
    if bg_diff is not None:
        parts.append(bg_diff[None].astype(np.float32) * 2.0 - 1.0)
    return np.concatenate(parts, axis=0)


def in_channels(use_background: bool) -> int:
    return 6 if use_background else 5
