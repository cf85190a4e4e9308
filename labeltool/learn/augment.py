"""Training augmentation for the learned proposer (pure numpy / OpenCV, seeded).

A few dozen corrected frames must stand for a whole video and for videos never seen, so
every training sample is redrawn each step:

- **geometry** (image, background channel, labels and loss weights together, one warp): a horizontal
  flip with the left and right labels swapped (p 0.5), a small affine (rotation +-10 deg,
  scale 0.85-1.15, shift +-8 % of the size; labels nearest-neighbour, edges replicated) and
  a random ``crop_wh`` window (cheaper training steps);
- **photometry** (image only): hue, saturation, per-channel gains (white balance),
  contrast, brightness and gamma (exposure drift), Gaussian blur (focus and motion), sensor
  noise, and JPEG re-compression at quality 30-90 (real videos are compressed).

:func:`augment` returns a new :class:`Sample` with the crop's offset in the work image (for
the position channels); inputs are never changed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    flip: float = 0.5
    rotate_deg: float = 10.0
    scale: tuple[float, float] = (0.85, 1.15)
    shift_frac: float = 0.08
    brightness: float = 0.25
    contrast: tuple[float, float] = (0.7, 1.3)
    gamma: tuple[float, float] = (0.7, 1.4)
    saturation: tuple[float, float] = (0.6, 1.4)
    hue_deg: float = 8.0
    gains: float = 0.1
    blur_p: float = 0.3
    noise_p: float = 0.5
    noise_sigma: float = 8.0
    jpeg_p: float = 0.5
    jpeg_quality: tuple[int, int] = (30, 90)


class Sample(NamedTuple):
    """One augmented training sample at the crop size."""

    rgb: np.ndarray                  # (h, w, 3) uint8
    background: np.ndarray | None    # (h, w) float32 background channel, or None
    labels: np.ndarray               # (h, w) uint8 class map
    weight: np.ndarray | None        # (h, w) float32 per-pixel loss weight, or None
    offset_xy: tuple[int, int]       # where the crop lies in the work image
    cover: np.ndarray | None = None  # (h, w, 2) float32 left/right tool coverage, or None
    tipmap: np.ndarray | None = None  # (h, w, 2) float32 left/right tip heatmaps, or None


def warp_matrix(rng: np.random.Generator, size_wh: tuple[int, int], crop_wh: tuple[int, int],
                cfg: AugmentConfig, focus_xy: tuple[float, float] | None = None
                ) -> tuple[np.ndarray, bool, tuple[int, int]]:
    """``(2x3 matrix, flipped, crop offset xy)``: flip, affine and crop as one warp. With
    ``focus_xy`` (a point of the image) the crop is placed at random among the positions
    that keep the warped point inside it."""
    w, h = size_wh
    cw, ch = min(crop_wh[0], w), min(crop_wh[1], h)
    flipped = bool(rng.random() < cfg.flip)
    flip = np.array([[-1.0, 0.0, w - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) if flipped else np.eye(3)
    rot = cv2.getRotationMatrix2D((w / 2.0, h / 2.0), rng.uniform(-cfg.rotate_deg, cfg.rotate_deg),
                                  rng.uniform(*cfg.scale))
    rot[0, 2] += rng.uniform(-cfg.shift_frac, cfg.shift_frac) * w
    rot[1, 2] += rng.uniform(-cfg.shift_frac, cfg.shift_frac) * h
    if focus_xy is None:
        x0, y0 = int(rng.integers(0, w - cw + 1)), int(rng.integers(0, h - ch + 1))
    else:
        fx, fy = (np.vstack([rot, [0.0, 0.0, 1.0]]) @ flip @ np.array([focus_xy[0], focus_xy[1], 1.0]))[:2]
        lo_x, hi_x = min(max(int(fx) - cw + 1, 0), w - cw), min(max(int(fx), 0), w - cw)
        lo_y, hi_y = min(max(int(fy) - ch + 1, 0), h - ch), min(max(int(fy), 0), h - ch)
        x0, y0 = int(rng.integers(lo_x, hi_x + 1)), int(rng.integers(lo_y, hi_y + 1))
    crop = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    m = crop @ np.vstack([rot, [0.0, 0.0, 1.0]]) @ flip
    return m[:2], flipped, (x0, y0)


def geometric(rng: np.random.Generator, rgb: np.ndarray, bg: np.ndarray | None, labels: np.ndarray,
              crop_wh: tuple[int, int], cfg: AugmentConfig, weight: np.ndarray | None = None,
              cover: np.ndarray | None = None, tipmap: np.ndarray | None = None,
              focus_xy: tuple[float, float] | None = None) -> Sample:
    """Flip (left/right labels swapped), affine and crop (around ``focus_xy`` when given,
    :func:`warp_matrix`), applied to every map alike (the
    coverage and tip heatmaps resampled linearly, like the image, so a shifted outline or tip
    keeps its sub-pixel place; their left/right channels swapped by a flip)."""
    h, w = labels.shape
    m, flipped, offset = warp_matrix(rng, (w, h), crop_wh, cfg, focus_xy)
    size = (min(crop_wh[0], w), min(crop_wh[1], h))
    rgb = cv2.warpAffine(rgb, m, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    out = cv2.warpAffine(labels, m, size, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    if flipped:
        swapped = out.copy()
        swapped[out == 1], swapped[out == 2] = 2, 1
        out = swapped

    def warp(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else cv2.warpAffine(a, m, size, flags=cv2.INTER_LINEAR,
                                                     borderMode=cv2.BORDER_REPLICATE)

    def warp_pair(a: np.ndarray | None) -> np.ndarray | None:
        a = warp(a)
        return np.ascontiguousarray(a[..., ::-1]) if a is not None and flipped else a

    return Sample(rgb, warp(bg), out, warp(weight), offset, warp_pair(cover), warp_pair(tipmap))


def _lut(values: np.ndarray) -> np.ndarray:
    return np.clip(np.round(values), 0, 255).astype(np.uint8)


def photometric(rng: np.random.Generator, rgb: np.ndarray, cfg: AugmentConfig) -> np.ndarray:
    """Colour, exposure, blur, noise and compression changes of a uint8 RGB image."""
    levels = np.arange(256, dtype=np.float64)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)  # uint8: H in 0..179
    shift = rng.uniform(-cfg.hue_deg, cfg.hue_deg) / 2.0
    hue = ((levels + shift) % 180.0)
    hue[180:] = levels[180:]
    sat = levels * rng.uniform(*cfg.saturation)
    hsv = cv2.merge([cv2.LUT(hsv[..., 0], _lut(hue)), cv2.LUT(hsv[..., 1], _lut(sat)), hsv[..., 2]])
    img = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    # gains, contrast about the image mean, brightness and gamma: one lookup table per channel
    mean = float(img.mean())
    contrast, bright = rng.uniform(*cfg.contrast), 1.0 + rng.uniform(-cfg.brightness, cfg.brightness)
    gamma = rng.uniform(*cfg.gamma)
    tables = []
    for gain in 1.0 + rng.uniform(-cfg.gains, cfg.gains, size=3):
        v = ((levels * gain - mean) * contrast + mean) * bright
        tables.append(_lut(255.0 * (np.clip(v, 0, 255) / 255.0) ** gamma))
    img = cv2.merge([cv2.LUT(np.ascontiguousarray(img[..., c]), tables[c]) for c in range(3)])
    if rng.random() < cfg.blur_p:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.5, 1.5))
    if rng.random() < cfg.noise_p:
        noise = np.zeros(img.shape, np.int16)
        cv2.randn(noise, 0, rng.uniform(1.0, cfg.noise_sigma))
        img = np.clip(img.astype(np.int16) + noise, 0, 255).astype(np.uint8)
    if rng.random() < cfg.jpeg_p:
        q = int(rng.integers(cfg.jpeg_quality[0], cfg.jpeg_quality[1] + 1))
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, q])  # channel order is irrelevant here
        if ok:
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return np.ascontiguousarray(img)


def augment(rng: np.random.Generator, rgb: np.ndarray, bg: np.ndarray | None, labels: np.ndarray,
            crop_wh: tuple[int, int], cfg: AugmentConfig = AugmentConfig(), weight: np.ndarray | None = None,
            cover: np.ndarray | None = None, tipmap: np.ndarray | None = None,
            focus_xy: tuple[float, float] | None = None) -> Sample:
    """One redrawn training sample (geometry for every map, photometry for the image)."""
    sample = geometric(rng, rgb, bg, labels, crop_wh, cfg, weight, cover, tipmap, focus_xy)
    return sample._replace(rgb=photometric(rng, sample.rgb, cfg))
