"""``classical``: the embedded, weight-free proposer (OpenCV + scikit-image).

The bench-top scene is a pink-red suture pad seen from above with two grey metal
instruments coming in through the frame border. Segmentation runs at ``work_scale`` of
the frame (half size by default, for speed); masks are scaled back smoothly. Per frame:

1. **Appearance** (:func:`tool_evidence`): a pixel is *core* tool when its chromaticity is
   neutral (red-ness below ``neutral_frac`` of the pad's median red-ness, not blue, not a
   highlight) or when it is much darker than the pad around it (below ``dark_ratio`` of
   the local pad brightness, estimated at low resolution from pixels that do not look
   like tool) without being redder than the pad (the incision). The metal's pad-tinted
   underside is *weak* evidence: darker than ``weak_ratio`` of the pad and within
   ``grow_px`` of the core. Specular highlights count when broad and framed by metal
   (``bright_embed`` of their rim is tool), so the needle's glint does not.
2. **Shaft geometry** (:func:`~labeltool.propose.instruments.tool_components`): a region must be larger than
   ``min_area_px`` and enter from the frame border (the shaft passes through it), or
   overlap the previous frame's tool masks and be as thick as a shaft (temporal
   consistency: a shaft cut in two by the other tool). Holes are filled. Thin branches
   (what an opening of ``thin_frac`` x the shaft radius removes: jaws, needle wire) are
   kept only where they are at least ``wire_frac`` as thick as the thickest one (the jaws;
   the needle's wire is ~0.36 of a jaw) and survive an opening by a line ``line_frac`` shaft
   radii long along the wrist axis (a jaw runs along it; a needle held in the jaws crosses
   it). What is left must hang off the shaft and clevis. A region entering from the border
   thinner than ``min_shaft_px`` (radius) is thread or wire, not a tool.
3. **Left / right** (:func:`~labeltool.propose.instruments.assign_tools`): a region that covers both tools' previous
   masks (they touch or cross) is split by the nearer previous shaft axis; one whose
   border contacts form two clusters far apart by a watershed from the two entries.
   Otherwise a region goes to the tool whose previous mask it overlaps most, and without
   one to the side of the frame its border contact lies on.
4. **Tip**: :func:`labeltool.propose.tips.mask_to_tip_xy` (``front`` rule by default).

Score: the fraction of the mask that is core evidence, times a size factor that drops
for masks under ``4 * min_area_px``. Developed on synthetic seeds 0-3, 11, 101, 202, 303 and 404; the accuracy tests use
seed 2027, which was not looked at while tuning.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import cv2
import numpy as np

from labeltool.propose.base import Proposer, ToolResult
from labeltool.propose.instruments import assign_tools, ellipse, tool_components
from labeltool.propose.tips import DEFAULT_TIP_RULE, TIP_RULES, mask_to_tip_xy
from labeltool.record import TOOLS


@dataclass(frozen=True)
class ClassicalParams:
    neutral_frac: float = 0.45   # red-ness below this fraction of the pad's = neutral
    blue_max: float = 0.06       # blue-ness above this = thread / ink, never tool
    core_blue_max: float = 0.03
    bright_level: float = 170.0  # mean RGB above this is a highlight (kept only if broad)
    dark_ratio: float = 0.5      # darker than this fraction of the local pad = tool
    weak_ratio: float = 0.75     # underside: darker than this and next to the core
    dark_red_frac: float = 1.5   # dark pixels redder than this fraction of the pad = incision
    grow_px: int = 9
    thin_frac: float = 0.4       # opening diameter / widest shaft radius: finds thin branches
    wire_frac: float = 0.6       # thinner than this fraction of the jaws' width = needle wire
    bright_open_px: int = 5
    bright_embed: float = 0.5    # a highlight is metal if this much of its rim is tool
    open_px: int = 1
    min_area_px: int = 300
    hole_max_px: int = 5000
    split_gap_px: float = 120.0  # border contacts further apart than this = two tools
    min_shaft_px: float = 5.0    # a region entering from the border must be this thick (radius): not thread
    line_frac: float = 0.35      # jaws survive an opening by a line this many shaft radii long along the wrist
    work_scale: float = 0.5      # segment at this fraction of the frame size (speed)


@dataclass
class Evidence:
    core: np.ndarray   # (H, W) uint8 0/1
    tool: np.ndarray   # (H, W) uint8 0/1, core + underside + broad highlights
    level: np.ndarray  # (H, W) uint8 mean of R, G, B
    pad_level: np.ndarray  # (H, W) uint8 local pad brightness (same scale)


def _ratio_below(a: np.ndarray, bc_mean: np.ndarray, frac: float) -> np.ndarray:
    """``a - bc_mean < frac * (a + 2 bc_mean + 30)`` as uint8 0/255 (saturating uint8 maths).

    With ``a = R`` and ``bc_mean = (G+B)/2`` this is "red-ness below ``frac``"; with
    ``a = B`` and ``bc_mean = (R+G)/2`` "blue-ness below ``frac``".
    """
    score = cv2.addWeighted(a, 1.0 - frac, bc_mean, -(1.0 + 2.0 * frac), 128.0 - 30.0 * frac)
    return cv2.compare(score, 128, cv2.CMP_LT)


def tool_evidence(rgb: np.ndarray, p: ClassicalParams = ClassicalParams()) -> Evidence:
    """Per-pixel tool evidence for one ``(H, W, 3)`` uint8 RGB frame.

    Chromaticities are ratios to ``R + G + B + 30``: red-ness ``R - (G+B)/2`` and blue-ness
    ``B - (R+G)/2``; the pad's red-ness is the median over a sparse grid of the frame.
    """
    h, w = rgb.shape[:2]
    sub = rgb[::8, ::8].astype(np.float32)
    pad_red = float(np.median((sub[..., 0] - 0.5 * (sub[..., 1] + sub[..., 2])) / (sub.sum(-1) + 30.0)))
    pad_red = max(pad_red, 1e-3)
    r, g, b = cv2.split(rgb)
    gb, rg = cv2.addWeighted(g, 0.5, b, 0.5, 0.0), cv2.addWeighted(r, 0.5, g, 0.5, 0.0)
    neutral_chroma = _ratio_below(r, gb, p.neutral_frac * pad_red)
    not_red = _ratio_below(r, gb, p.dark_red_frac * pad_red)  # the incision is darker AND redder
    not_blue = _ratio_below(b, rg, p.blue_max)
    core_blue = _ratio_below(b, rg, p.core_blue_max)
    level = cv2.addWeighted(rg, 2.0 / 3.0, b, 1.0 / 3.0, 0.0)
    neutral_any = cv2.bitwise_and(neutral_chroma, not_blue)
    not_bright = cv2.compare(level, p.bright_level, cv2.CMP_LT)
    neutral = cv2.bitwise_and(neutral_any, not_bright)
    # Local pad brightness: a low-resolution average of pixels that do not look like tool.
    sw, sh = max(w // 8, 1), max(h // 8, 1)
    weight = (cv2.resize(neutral, (sw, sh), interpolation=cv2.INTER_AREA) < 13).astype(np.float32)
    small = cv2.resize(level, (sw, sh), interpolation=cv2.INTER_AREA).astype(np.float32)
    pad_small = cv2.GaussianBlur(small * weight, (0, 0), 3) / (cv2.GaussianBlur(weight, (0, 0), 3) + 1e-4)

    def thr(frac: float) -> np.ndarray:
        return cv2.resize(np.clip(frac * pad_small, 0, 255).astype(np.uint8), (w, h), interpolation=cv2.INTER_LINEAR)

    dark = cv2.bitwise_and(cv2.compare(level, thr(p.dark_ratio), cv2.CMP_LT), not_red)
    core = cv2.bitwise_and(cv2.bitwise_or(neutral, dark), core_blue)
    if p.open_px > 1:
        core = cv2.morphologyEx(core, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    near = cv2.dilate(core, ellipse(2 * p.grow_px + 1))
    weak = cv2.bitwise_and(cv2.bitwise_and(cv2.compare(level, thr(p.weak_ratio), cv2.CMP_LT), core_blue),
                           cv2.bitwise_and(not_red, near))
    # Highlights (specular stripes) count where broad; thin bright wire (the needle) does not.
    bright = cv2.morphologyEx(cv2.bitwise_and(neutral_any, cv2.bitwise_not(not_bright)), cv2.MORPH_OPEN,
                              ellipse(p.bright_open_px))
    bright = _embedded(bright, cv2.bitwise_or(core, weak), p.bright_embed)
    tool = cv2.bitwise_or(cv2.bitwise_or(core, weak), bright)
    return Evidence(core=core // 255, tool=tool // 255, level=level, pad_level=thr(1.0))


def _embedded(bright: np.ndarray, dark: np.ndarray, min_frac: float) -> np.ndarray:
    """Highlights lying in the metal: bright blobs whose rim is mostly darker tool pixels.

    A specular stripe on a shaft is framed by shaded metal; the needle's glint sticks out
    into the pad and is dropped.
    """
    n, lab, stats, _ = cv2.connectedComponentsWithStats(bright, connectivity=8)
    if n <= 1:
        return bright
    out = np.zeros_like(bright)
    h, w = bright.shape
    for i in range(1, n):
        x, y, bw, bh, _ = stats[i]
        x0, y0, x1, y1 = max(x - 2, 0), max(y - 2, 0), min(x + bw + 2, w), min(y + bh + 2, h)
        comp = (lab[y0:y1, x0:x1] == i).astype(np.uint8)
        rim = cv2.dilate(comp, np.ones((3, 3), np.uint8)) - comp
        on_border = (x == 0) | (y == 0) | (x + bw == w) | (y + bh == h)
        total = int(rim.sum())
        framed = int(np.count_nonzero(rim & (dark[y0:y1, x0:x1] > 0)))
        if on_border or (total and framed >= min_frac * total):
            out[y0:y1, x0:x1] |= comp * 255
    return out


class ClassicalProposer(Proposer):
    """Appearance + shaft geometry + entry from the border + temporal consistency."""

    name = "classical"
    version = 1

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
        super().__init__(tip_rule=tip_rule, **asdict(self.p))
        self.tip_rule = tip_rule

    def _work_params(self) -> ClassicalParams:
        """Pixel lengths and areas for the working resolution (all options are full-size)."""
        s = self.p.work_scale
        odd = lambda v: max(1, int(round(v * s)) | 1)  # noqa: E731
        return replace(self.p, grow_px=max(1, int(round(self.p.grow_px * s))), min_shaft_px=self.p.min_shaft_px * s,
                       bright_open_px=odd(self.p.bright_open_px),
                       open_px=odd(self.p.open_px), min_area_px=max(1, int(self.p.min_area_px * s * s)),
                       hole_max_px=max(1, int(self.p.hole_max_px * s * s)))

    def reset_state(self, previous: dict | None) -> None:
        self._prev_small: dict[str, np.ndarray | None] | None = None  # last frame, working size

    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        h, w = rgb.shape[:2]
        s = self.p.work_scale
        sw, sh = max(1, int(round(w * s))), max(1, int(round(h * s)))
        small = rgb if (sw, sh) == (w, h) else cv2.resize(rgb, (sw, sh), interpolation=cv2.INTER_AREA)
        wp = self._work_params()
        prev = getattr(self, "_prev_small", None)
        if prev is None:  # first frame of a video, or resumed: scale the handed-over masks
            prev = {t: _resize_mask(self.previous(t)[0], (sh, sw)) for t in TOOLS}
        ev = tool_evidence(small, wp)
        masks, notes = assign_tools(tool_components(ev, prev, wp), prev, (sw, sh), wp)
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
            tip = mask_to_tip_xy(m_small, tool, self.tip_rule)  # lengths scale with the width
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
