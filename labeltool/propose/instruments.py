"""Shaft geometry and left/right assignment for the ``classical`` proposer (pure).

From per-pixel tool evidence (:func:`labeltool.propose.classical.tool_evidence`) to one
mask per tool: candidate regions that enter through the entry edge (the frame border inside
the field of view, and the rim of the field) or are tracked from the previous frame, thin
branches pruned to the jaws (the needle wire and thread cut off), and regions split or
assigned to the left and right tool. The rules are described in the ``classical`` module's
docstring; every length here is in working-resolution pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from labeltool.propose.tips import major_axis
from labeltool.record import TOOLS

if TYPE_CHECKING:
    from labeltool.propose.classical import ClassicalParams, Evidence


def ellipse(d: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))


@dataclass
class Region:
    """A candidate tool region as a crop: ``mask`` covers rows ``y0:y0+h``, cols ``x0:x0+w``."""

    mask: np.ndarray  # (h, w) bool
    y0: int
    x0: int
    on_border: bool

    def full(self, size_hw: tuple[int, int]) -> np.ndarray:
        out = np.zeros(size_hw, bool)
        h, w = self.mask.shape
        out[self.y0:self.y0 + h, self.x0:self.x0 + w] = self.mask
        return out

    def window(self, image: np.ndarray) -> np.ndarray:
        h, w = self.mask.shape
        return image[self.y0:self.y0 + h, self.x0:self.x0 + w]


def _fill_holes(mask: np.ndarray, max_area: int) -> np.ndarray:
    """Fill enclosed background pockets up to ``max_area`` pixels (highlights in the metal)."""
    inv = (~mask).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(inv, connectivity=4)
    if n <= 2:
        return mask
    h, w = mask.shape
    x, y, bw, bh, area = stats.T
    hole = (x > 0) & (y > 0) & (x + bw < w) & (y + bh < h) & (area <= max_area)
    hole[0] = False
    return mask | hole[lab]


def _max_radius(mask: np.ndarray) -> float:
    padded = cv2.copyMakeBorder(mask.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    return float(cv2.distanceTransform(padded, cv2.DIST_L2, 3).max())


def tool_components(
    evidence: Evidence, previous: dict[str, np.ndarray | None], p: ClassicalParams
) -> list[Region]:
    """Candidate tool regions: large, and entering through the entry edge or tracked."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(evidence.tool, connectivity=8)
    area = stats[:, cv2.CC_STAT_AREA]
    on_border = np.bincount(lab[evidence.edge], minlength=n) > 0
    big = area >= p.min_area_px
    keep = big & on_border
    prev = [m for m in previous.values() if m is not None]
    if prev:
        prev_any = prev[0] if len(prev) == 1 else (prev[0] | prev[1])
        tracked = np.bincount(lab[prev_any], minlength=n) > 0.3 * area
        keep |= big & tracked
    keep[0] = False
    regions, radii = [], []
    for i in np.nonzero(keep)[0]:
        full = _with_attachments(lab, i, keep, area, p)
        ys, xs = np.nonzero(full)
        x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
        sub = _fill_holes(full[y0:y1, x0:x1], p.hole_max_px)
        regions.append(Region(mask=sub, y0=y0, x0=x0, on_border=bool(on_border[i])))
        radii.append(_max_radius(sub))
    # A tracked piece away from the border must be as thick as a shaft (not a dropped needle).
    shaft_r = max((r for reg, r in zip(regions, radii) if reg.on_border), default=0.0)
    out = []
    for reg, radius in zip(regions, radii):
        ref = radius if reg.on_border else max(radius, shaft_r)
        if not reg.on_border and radius < p.thin_frac * ref:
            continue
        if reg.on_border and radius < p.min_shaft_px:  # thread or wire leaving the frame
            continue
        reg.mask = _prune_thin(reg, ref, p, evidence)
        if int(reg.mask.sum()) >= p.min_area_px:
            out.append(reg)
    return out


def _with_attachments(lab: np.ndarray, i: int, keep: np.ndarray, area: np.ndarray, p: ClassicalParams) -> np.ndarray:
    """Component ``i`` plus the unselected pieces within ``attach_px`` of it, bridged.

    A silver wrist and jaws often show as a piece of their own, cut from the black shaft by
    a gap where the clevis matches the background; they hang off the shaft's end.
    """
    full = lab == i
    if p.attach_px <= 0:
        return full
    k = ellipse(2 * p.attach_px + 1)
    near = cv2.dilate(full.astype(np.uint8), k) > 0
    others = np.unique(lab[near & ~full])
    others = [j for j in others if j and not keep[j] and area[j] >= max(4, p.min_area_px // 20)]
    if not others:
        return full
    merged = full | np.isin(lab, others)
    bridged = cv2.morphologyEx(merged.astype(np.uint8), cv2.MORPH_CLOSE, k) > 0
    return merged | (bridged & near)


def _prune_thin(reg: Region, radius: float, p: ClassicalParams, evidence: Evidence) -> np.ndarray:
    """Cut off the needle wire, keep the jaws.

    Thin branches are what an opening scaled to the shaft radius removes: the jaws, the
    needle's wire and thread still attached. An instrument's jaw is ~2.7x as thick as the
    wire (2.2 vs 0.8 mm), so branches thinner than ``wire_frac`` of the thickest branch
    are wire and go; the rest stay.
    """
    sub = cv2.copyMakeBorder(reg.mask.astype(np.uint8), 2, 2, 2, 2, cv2.BORDER_CONSTANT, value=0)
    d = max(p.open_px, int(round(p.thin_frac * radius)) | 1)
    opened = cv2.morphologyEx(sub, cv2.MORPH_OPEN, ellipse(d))
    thin = cv2.bitwise_and(sub, cv2.bitwise_not(opened) & 1)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(thin, connectivity=8)
    body = opened
    if n > 1:
        # The wire hangs off the jaws (one branch): open the branches at the jaws' scale, and
        # along the wrist axis (a jaw runs along it; the needle held in the jaws crosses it).
        jaw_r = float(cv2.distanceTransform(thin, cv2.DIST_L2, 3).max())
        d2 = max(p.open_px, int(round(2.0 * p.wire_frac * jaw_r)) | 1)
        jaws = cv2.morphologyEx(thin, cv2.MORPH_OPEN, ellipse(d2))
        if p.line_frac > 0 and body.any():
            axis = _wrist_axis(body, reg, evidence.edge, radius)
            length = max(3, int(round(p.line_frac * radius)))
            along = cv2.morphologyEx(thin, cv2.MORPH_OPEN, _line_kernel(axis, length))
            jaws = jaws & along
        opened = opened | jaws
    n, lab, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= p.min_area_px
    if body.any():  # jaws count only where they hang off the shaft and clevis
        big &= np.bincount(lab[body > 0], minlength=n) > 0
    big[0] = False
    return big[lab][2:-2, 2:-2]


def _line_kernel(axis_xy: np.ndarray, length: int) -> np.ndarray:
    """A ``length``-pixel line through the centre of a square kernel, along ``axis_xy``."""
    k = length | 1
    c = k // 2
    dx, dy = axis_xy * (k - 1) / 2.0
    kernel = np.zeros((k, k), np.uint8)
    cv2.line(kernel, (int(round(c - dx)), int(round(c - dy))), (int(round(c + dx)), int(round(c + dy))), 1, 1)
    return kernel


def _wrist_axis(body: np.ndarray, reg: Region, edge: np.ndarray, radius: float) -> np.ndarray:
    """Unit xy direction of the body's distal part (the clevis); the sign is arbitrary.

    The distal end is the one away from where the region enters the frame (for a tracked
    piece that touches no border, the end away from its top-left corner).
    """
    ys, xs = np.nonzero(body)
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    contacts = border_contacts(reg.full(edge.shape), edge)
    entry = contacts.mean(0) - (reg.x0, reg.y0) + 2.0 if len(contacts) else pts.min(0)  # crop coords, 2 px pad
    axis = major_axis(pts)
    along = (pts - entry) @ axis
    if (pts.mean(0) - entry) @ axis < 0:
        along = -along
    distal = pts[along > along.max() - 1.5 * radius]
    return major_axis(distal) if len(distal) >= 3 else axis


def border_contacts(mask: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """``(N, 2)`` xy of a full-frame mask's pixels on the entry edge (``edge``, same shape)."""
    ys, xs = np.nonzero(mask & edge)
    return np.stack([xs, ys], axis=1).astype(np.float64)


def _split_crossing(comp: np.ndarray, contacts: np.ndarray, gap: float) -> list[np.ndarray] | None:
    """Two tools in one region: split it by a watershed from its two entries."""
    if len(contacts) < 2:
        return None
    order = np.argsort(contacts[:, 0] + 1e-3 * contacts[:, 1])
    pts = contacts[order]
    jumps = np.hypot(*np.diff(pts, axis=0).T)
    k = int(np.argmax(jumps)) if len(jumps) else -1
    if k < 0 or jumps[k] < gap:
        return None
    from skimage.segmentation import watershed

    markers = np.zeros(comp.shape, np.int32)
    for label, group in ((1, pts[: k + 1]), (2, pts[k + 1:])):
        gx, gy = group.astype(int).T
        markers[gy, gx] = label
    dist = cv2.distanceTransform(comp.astype(np.uint8), cv2.DIST_L2, 3)
    ws = watershed(-dist, markers, mask=comp)
    parts = [ws == 1, ws == 2]
    return parts if all(p.any() for p in parts) else None


def _split_by_previous(reg: Region, previous: dict[str, np.ndarray | None], min_px: int) -> dict[str, np.ndarray] | None:
    """A region covering both tools' previous masks (they touch or cross): each pixel goes
    to the tool whose previous shaft axis (a straight line through its mask) is nearer,
    which stays right through an X-shaped crossing."""
    prev = {t: m for t, m in previous.items() if m is not None}
    if len(prev) < 2 or any(np.count_nonzero(reg.mask & reg.window(m)) < min_px for m in prev.values()):
        return None
    h, w = reg.mask.shape
    gy, gx = np.mgrid[reg.y0:reg.y0 + h, reg.x0:reg.x0 + w]
    dist = {}
    for tool, m in prev.items():
        ys, xs = np.nonzero(m)
        pts = np.stack([xs, ys], axis=1).astype(np.float64)
        centre = pts.mean(0)
        _, vecs = np.linalg.eigh(np.cov((pts - centre).T))
        ux, uy = vecs[:, 1]
        dist[tool] = np.abs((gx - centre[0]) * uy - (gy - centre[1]) * ux)
    left_nearer = dist["left"] <= dist["right"]
    return {"left": reg.mask & left_nearer, "right": reg.mask & ~left_nearer}


def assign_tools(
    regions: list[Region], previous: dict[str, np.ndarray | None], edge: np.ndarray, p: ClassicalParams
) -> tuple[dict[str, np.ndarray | None], dict[str, Any]]:
    """Left/right masks from candidate regions (see the module docstring); ``edge`` is the
    ``(h, w)`` entry edge."""
    h, w = edge.shape
    notes: dict[str, Any] = {}
    out: dict[str, np.ndarray | None] = {t: None for t in TOOLS}

    def put(tool: str, mask: np.ndarray) -> None:
        out[tool] = mask if out[tool] is None else (out[tool] | mask)

    for reg in regions:
        by_prev = _split_by_previous(reg, previous, p.min_area_px)
        if by_prev is not None:
            notes["split_crossing"] = True
            for tool, part in by_prev.items():
                put(tool, Region(part, reg.y0, reg.x0, reg.on_border).full((h, w)))
            continue
        full = reg.full((h, w))
        contacts = border_contacts(full, edge)
        split = _split_crossing(full, contacts, p.split_gap_px * w / 640.0) if reg.on_border else None
        if split:
            notes["split_crossing"] = True
        for piece in split or [full]:
            pts = border_contacts(piece, edge) if split else contacts
            overlaps = {t: int(np.count_nonzero(piece & m)) for t, m in previous.items() if m is not None}
            if len(pts):  # an instrument's entry stays on its own side (its port is fixed)
                tool = "left" if pts[:, 0].mean() < w / 2 else "right"
            elif overlaps and max(overlaps.values()) > 0:
                tool = max(overlaps, key=overlaps.get)
            else:
                tool = "left" if reg.x0 + np.nonzero(reg.mask)[1].mean() < w / 2 else "right"
            put(tool, piece)
    return out, notes
