"""``classical``: the embedded, weight-free proposer (OpenCV + scikit-image).

It relies on cues that hold on real bench-top video rather than on one scene's colours.
Segmentation runs at ``work_scale`` of the frame (half size by default, for speed); masks
are scaled back smoothly.

1. **What is static** (:mod:`labeltool.propose.background`): before a video's first frame
   the runner hands over ``sample_frames`` stored frames spread over the whole video; their
   temporal median is the bench, pad and clutter, their spread the noise per pixel, and
   never-lit regions (letterbox bars, outside a circular field of view) are excluded.
2. **Evidence** (:func:`tool_evidence`): the frame's exposure is matched to the background
   (per-channel gain, the median ratio over pixels that look static: lighting drift and
   flicker). A pixel is *core* tool when it leaves the 3x3 range of the background by
   ``diff_sigma`` noise levels and ``diff_min`` grey levels; *weak* when it leaves it by
   ``weak_sigma`` levels within ``grow_px`` of the core (a black shaft over a dark bench
   differs little). A change that only darkens a bright surface by a common factor with
   its colour kept (``shadow_ratio``, ``shadow_chroma``) is a shadow, not a tool.
3. **Shaft geometry** (:func:`~labeltool.propose.instruments.tool_components`): a region must
   be larger than ``min_area_px`` and come in through the entry edge (frame border in view,
   rim of the field of view), or overlap the previous frame's tool masks and be as thick as
   a shaft. Holes are filled. Thin branches are kept only where they are as thick as jaws
   (``wire_frac``) and survive an opening by a short line along the wrist axis
   (``line_frac``): the needle wire and thread are cut off. A region entering through the
   edge thinner than ``min_shaft_px`` (radius) is thread.
4. **Left / right** (:func:`~labeltool.propose.instruments.assign_tools`): an instrument's
   entry stays on its own side of the frame (its port is fixed), so a region entering
   through the edge goes to the side its entry lies on; a region covering both tools'
   previous masks is split along the previous shaft axes, one entering twice by a
   watershed from its two entries; a piece away from the edge goes to the tool whose
   previous mask it overlaps.
5. **Tip**: :func:`labeltool.propose.tips.mask_to_tip_xy` (``front`` rule by default), with
   the entry edge of the field of view.

Score: the fraction of the mask that is core evidence, times a size factor that drops for
masks under ``4 * min_area_px``. Developed on synthetic seeds 31-35 (``jigsaws``, ``tissue``,
``boxtrainer``, ``pad``); the accuracy tests and the per-scene bench use seeds that were not
rendered while tuning.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import cv2
import numpy as np

from labeltool.propose.background import VideoBackground, build_background
from labeltool.propose.base import Proposer, ToolResult, VideoInfo
from labeltool.propose.hub import ProposerError
from labeltool.propose.instruments import assign_tools, ellipse, tool_components
from labeltool.propose.tips import DEFAULT_TIP_RULE, TIP_RULES, mask_to_tip_xy
from labeltool.record import TOOLS


@dataclass(frozen=True)
class ClassicalParams:
    diff_sigma: float = 3.0      # core: leaves the background range by this many noise levels ...
    diff_min: float = 9.0        # ... and by this many grey levels
    weak_sigma: float = 1.5      # weak evidence near the core
    weak_min: float = 4.0
    shadow_ratio: tuple[float, float] = (0.3, 0.92)  # darkened by a common factor in this range ...
    shadow_chroma: float = 0.03  # ... with chromaticity kept within this = shadow
    grow_px: int = 9
    thin_frac: float = 0.4       # opening diameter / widest shaft radius: finds thin branches
    wire_frac: float = 0.6       # thinner than this fraction of the jaws' width = needle wire
    open_px: int = 3
    close_px: int = 5
    attach_px: int = 8           # pieces within this of a shaft region hang off it (a wrist cut off by a gap)
    min_area_px: int = 300
    hole_max_px: int = 5000
    split_gap_px: float = 120.0  # border contacts further apart than this = two tools
    min_shaft_px: float = 5.0    # a region entering from the border must be this thick (radius): not thread
    line_frac: float = 0.35      # jaws survive an opening by a line this many shaft radii long along the wrist
    dark_ratio: float = 0.45     # darker than this fraction of a bright surface = instrument
    bright_surface: float = 90.0  # luminance of a surface a dark instrument stands out on
    metal_desat: float = 0.08    # metal: this much less saturated than the surface behind it
    red_min: float = 0.3         # R - max(G, B) above this fraction of R (and 20 levels) = ink or tissue
    work_scale: float = 0.5      # segment at this fraction of the frame size (speed)
    sample_frames: int = 48      # frames of each video for the background model


@dataclass
class Evidence:
    core: np.ndarray   # (H, W) uint8 0/1
    tool: np.ndarray   # (H, W) uint8 0/1, core + weak evidence near it
    excess: np.ndarray  # (H, W) float32 departure from the background range in noise levels
    edge: np.ndarray   # (H, W) bool entry edge (frame border in view, rim of the field of view)
    valid: np.ndarray  # (H, W) bool inside the field of view


def _gain(rgb: np.ndarray, bg: VideoBackground) -> np.ndarray:
    """Per-channel exposure of the frame relative to the background (median ratio over a
    sparse grid of lit, static-looking pixels)."""
    f = rgb[::4, ::4].reshape(-1, 3).astype(np.float32)
    b = bg.rgb[::4, ::4].reshape(-1, 3)
    ok = bg.valid[::4, ::4].reshape(-1) & (b.min(axis=1) > 20)
    ratio = f[ok] / b[ok]
    if ratio.shape[0] < 50:
        return np.ones(3, np.float32)
    steady = np.all(np.abs(ratio - 1.0) < 0.25, axis=1)  # tools and thread change a lot
    use = ratio[steady] if steady.sum() >= 50 else ratio
    return np.median(use, axis=0).astype(np.float32)


def _channels(rgb: np.ndarray, gain: np.ndarray | None = None) -> list[np.ndarray]:
    """Contiguous float32 channels of ``(H, W, 3)`` ``rgb``, times a per-channel gain."""
    chans = cv2.split(rgb.astype(np.float32, copy=False))
    return chans if gain is None else [c * float(k) for c, k in zip(chans, gain)]


def _max3(c: list[np.ndarray]) -> np.ndarray:
    return np.maximum(np.maximum(c[0], c[1]), c[2])


def _min3(c: list[np.ndarray]) -> np.ndarray:
    return np.minimum(np.minimum(c[0], c[1]), c[2])


def _saturation(c: list[np.ndarray]) -> np.ndarray:
    """HSV saturation in 0..1 from three float channels."""
    hi = _max3(c)
    return (hi - _min3(c)) / np.maximum(hi, 8.0)


def _lum(c: list[np.ndarray]) -> np.ndarray:
    return 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]


def tool_evidence(rgb: np.ndarray, bg: VideoBackground, p: ClassicalParams = ClassicalParams()) -> Evidence:
    """Per-pixel tool evidence for one ``(H, W, 3)`` uint8 RGB frame at working size."""
    g = _gain(rgb, bg)
    f, lo, hi, base = _channels(rgb), _channels(bg.lo, g), _channels(bg.hi, g), _channels(bg.rgb, g)
    excess_lv = _max3([np.maximum(np.maximum(fc - hc, lc - fc), 0.0) for fc, lc, hc in zip(f, lo, hi)])
    z = excess_lv / bg.noise
    lum, base_lum = _lum(f), _lum(base)
    ratio = (lum + 4.0) / (base_lum + 4.0)
    f_sum, b_sum = f[0] + f[1] + f[2] + 12.0, base[0] + base[1] + base[2] + 12.0
    chroma = _max3([np.abs(fc / f_sum - bc / b_sum) for fc, bc in zip(f, base)])
    sat, base_sat = _saturation(f), _saturation(base)
    shadow = ((ratio > p.shadow_ratio[0]) & (ratio < p.shadow_ratio[1]) & (chroma < p.shadow_chroma)
              & (base_lum > 60) & (sat > base_sat - p.metal_desat))
    red_lv = f[0] - np.maximum(f[1], f[2])
    red = red_lv > np.maximum(p.red_min * f[0], 20.0)  # ink, tissue: not instrument (metal and black are grey)
    moved = (z > p.diff_sigma) & (excess_lv > p.diff_min) & ~shadow & ~red
    # A dark instrument on a bright surface, not red ink; metal: greyer than the surface it covers.
    dark = (lum < p.dark_ratio * base_lum) & (base_lum > p.bright_surface) & ~red
    metal = (sat < base_sat - p.metal_desat) & (z > p.weak_sigma) & (excess_lv > p.weak_min) & ~red
    core = ((moved | dark | metal) & bg.valid).astype(np.uint8)
    if p.open_px > 1:
        core = cv2.morphologyEx(core, cv2.MORPH_OPEN, ellipse(p.open_px))
    near = cv2.dilate(core, ellipse(2 * p.grow_px + 1)) > 0
    weak = (z > p.weak_sigma) & (excess_lv > p.weak_min) & bg.valid & ~shadow & ~red & near
    tool = (core > 0) | weak
    if p.close_px > 1:
        tool = cv2.morphologyEx(tool.astype(np.uint8), cv2.MORPH_CLOSE, ellipse(p.close_px)) > 0
    tool &= bg.valid
    return Evidence(core=core, tool=tool.astype(np.uint8), excess=z.astype(np.float32), edge=bg.edge, valid=bg.valid)


class ClassicalProposer(Proposer):
    """Static background + shaft geometry + entry through the edge + temporal consistency."""

    name = "classical"
    version = 2

    def __init__(self, *, tip_rule: str = DEFAULT_TIP_RULE, **overrides: Any) -> None:
        if tip_rule not in TIP_RULES:
            raise ValueError(f"unknown tip rule {tip_rule!r}; choose one of {', '.join(TIP_RULES)}")
        fields = set(ClassicalParams.__dataclass_fields__)
        bad = sorted(set(overrides) - fields)
        if bad:
            raise ValueError(f"unknown classical option(s) {', '.join(bad)}; known: {', '.join(sorted(fields))}")
        self.p = ClassicalParams(**overrides)
        if not 0.1 <= self.p.work_scale <= 1.0:
            raise ValueError(f"work_scale must lie in 0.1..1, got {self.p.work_scale}")
        if self.p.sample_frames < 3:
            raise ValueError(f"sample_frames must be at least 3, got {self.p.sample_frames}")
        super().__init__(tip_rule=tip_rule, **{k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self.p).items()})
        self.tip_rule = tip_rule
        self.video_sample_size = self.p.sample_frames
        self._bg: VideoBackground | None = None
        self._bg_video: int | None = None

    def _work_params(self) -> ClassicalParams:
        """Pixel lengths and areas for the working resolution (all options are full-size)."""
        s = self.p.work_scale
        odd = lambda v: max(1, int(round(v * s)) | 1)  # noqa: E731
        return replace(self.p, grow_px=max(1, int(round(self.p.grow_px * s))), min_shaft_px=self.p.min_shaft_px * s,
                       attach_px=int(round(self.p.attach_px * s)),
                       open_px=odd(self.p.open_px), close_px=odd(self.p.close_px),
                       min_area_px=max(1, int(self.p.min_area_px * s * s)),
                       hole_max_px=max(1, int(self.p.hole_max_px * s * s)))

    def _small(self, rgb: np.ndarray) -> np.ndarray:
        h, w = rgb.shape[:2]
        sw, sh = max(1, int(round(w * self.p.work_scale))), max(1, int(round(h * self.p.work_scale)))
        return rgb if (sw, sh) == (w, h) else cv2.resize(rgb, (sw, sh), interpolation=cv2.INTER_AREA)

    def prepare_video(self, video: VideoInfo, sample: list[tuple[int, np.ndarray]]) -> None:
        """Build the video's background model from ``sample`` (see the module docstring)."""
        self._bg = build_background([self._small(rgb) for _, rgb in sample])
        self._bg_video = video.video_id

    def reset_state(self, previous: dict | None) -> None:
        self._prev_small: dict[str, np.ndarray | None] | None = None  # last frame's masks, working size

    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        if self._bg is None or self.video is None or self._bg_video != self.video.video_id:
            raise ProposerError("classical needs the video's background first: run it with run_proposer "
                                "(labeltool propose), or call prepare_video(video, frames spread over the video) "
                                "before start_video")
        h, w = rgb.shape[:2]
        small = self._small(rgb)
        sh, sw = small.shape[:2]
        if self._bg.rgb.shape[:2] != (sh, sw):
            raise ProposerError(f"frame size {w}x{h} differs from the frames the background was built from")
        wp = self._work_params()
        prev = getattr(self, "_prev_small", None)
        if prev is None:  # first frame of a video, or resumed: scale the handed-over masks
            prev = {t: _resize_mask(self.previous(t)[0], (sh, sw)) for t in TOOLS}
        ev = tool_evidence(small, self._bg, wp)
        regions = tool_components(ev, prev, wp)
        masks, notes = assign_tools(regions, prev, ev.edge, wp)
        self._prev_small = masks
        sx, sy = w / sw, h / sh
        out = {}
        for tool in TOOLS:
            m_small = masks[tool]
            if m_small is None:
                out[tool] = ToolResult(mask=None, score=0.0, flags=dict(notes))
                continue
            area = int(np.count_nonzero(m_small))
            core_frac = float(np.count_nonzero(ev.core[m_small])) / area if area else 0.0
            size = min(1.0, area / (4.0 * wp.min_area_px))
            tip = mask_to_tip_xy(m_small, tool, self.tip_rule, edge=ev.edge)  # lengths scale with the width
            if tip is not None:  # pixel centres: full = (small + 0.5) * scale - 0.5
                tip = ((tip[0] + 0.5) * sx - 0.5, (tip[1] + 0.5) * sy - 0.5)
            out[tool] = ToolResult(mask=_resize_mask(m_small, (h, w)), tip_xy=tip,
                                   score=round(core_frac * size, 4), flags=dict(notes))
        return out


def _resize_mask(mask: np.ndarray | None, size_hw: tuple[int, int]) -> np.ndarray | None:
    """Smooth (bilinear, then threshold) resize of a bool mask."""
    if mask is None or mask.shape == size_hw:
        return mask
    up = cv2.resize(mask.astype(np.uint8) * 255, (size_hw[1], size_hw[0]), interpolation=cv2.INTER_LINEAR)
    return up > 127
