"""Mask → one polygon → mask, rasterised with ultralytics' own polygon2mask."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from labeltool.export.polygons import (
    denormalise_xy,
    external_polygons,
    mask_to_polygon,
    mask_to_rings,
    normalise_xy,
    polygon_to_crop,
    polygon_to_mask,
)
from labeltool.masks import mask_to_xyxy
from tests.export.builders import n_holes, n_parts

H, W = 48, 64


def _mask(draw) -> np.ndarray:
    m = np.zeros((H, W), dtype=np.uint8)
    draw(m)
    return m.astype(bool)


def _ring(m):  # a ring: one part with one hole
    cv2.circle(m, (30, 24), 15, 1, -1)
    cv2.circle(m, (30, 24), 6, 0, -1)


def _two_holes(m):
    cv2.rectangle(m, (5, 5), (55, 40), 1, -1)
    cv2.rectangle(m, (10, 10), (20, 30), 0, -1)
    cv2.rectangle(m, (30, 12), (45, 20), 0, -1)


def _island(m):  # a part inside the hole of another
    _ring(m)
    cv2.circle(m, (30, 24), 2, 1, -1)


def _two_parts(m):
    cv2.rectangle(m, (2, 2), (20, 20), 1, -1)
    cv2.rectangle(m, (24, 4), (50, 30), 1, -1)


def _border(m):  # a frame along all four edges: one part whose hole is the whole interior
    m[:, :6] = 1
    m[0, :] = 1
    m[-1, :] = 1
    m[:, -2:] = 1


def _corner_block(m):  # a tool entering from the bottom-right corner
    m[30:, 50:] = 1


def _full(m):
    m[:] = 1


def _pixel(m):
    m[7, 9] = 1


def _two_pixels(m):
    m[7, 9] = m[7, 10] = 1


def _corner_pixel(m):
    m[H - 1, W - 1] = 1


def _line(m):  # 1-pixel-wide diagonal line
    cv2.line(m, (3, 3), (40, 30), 1, 1)


def _tool_with_open_jaws(m):  # shaft plus a V of two jaws: a concave part with a notch
    cv2.line(m, (0, 40), (30, 20), 1, 5)
    cv2.line(m, (30, 20), (50, 8), 1, 3)
    cv2.line(m, (30, 20), (55, 22), 1, 3)


EXACT_CASES = [
    # (name, drawer): one connected part each, so the polygon must give the mask back exactly
    ("ring (hole)", _ring),
    ("two holes", _two_holes),
    ("touching the border", _border),
    ("corner block", _corner_block),
    ("full frame", _full),
    ("one pixel", _pixel),
    ("two pixels", _two_pixels),
    ("bottom-right corner pixel", _corner_pixel),
    ("1-px line", _line),
    ("open jaws", _tool_with_open_jaws),
]


@pytest.mark.parametrize("name,draw", EXACT_CASES, ids=[c[0] for c in EXACT_CASES])
def test_single_part_masks_come_back_exactly(name, draw):
    from ultralytics.data.utils import polygon2mask

    mask = _mask(draw)
    polygon = mask_to_polygon(mask)
    assert polygon.shape[1] == 2 and len(polygon) >= 3
    # through the text format: normalise, 6 decimals, denormalise, ultralytics' rasteriser
    norm = np.round(normalise_xy(polygon, (W, H)), 6)
    assert norm.min() >= 0.0 and norm.max() <= 1.0
    back = polygon2mask((H, W), [denormalise_xy(norm, (W, H)).reshape(-1)], color=1).astype(bool)
    assert np.array_equal(back, mask), f"{name}: {int((back != mask).sum())} pixels differ"
    assert np.array_equal(polygon_to_mask(denormalise_xy(norm, (W, H)), (H, W)), back)


@pytest.mark.parametrize("draw,extra_max", [(_two_parts, 4), (_island, 4)], ids=["two parts", "island in hole"])
def test_several_parts_lose_only_the_bridge_pixels(draw, extra_max):
    mask = _mask(draw)
    assert n_parts(mask) == 2
    back = polygon_to_mask(mask_to_polygon(mask), (H, W))
    assert not (mask & ~back).any(), "a part or a border pixel was lost"
    extra = int((back & ~mask).sum())
    assert 0 < extra <= extra_max  # the one-pixel bridge over the gap (3 px wide here)
    if draw is _island:
        assert n_holes(back) == 1  # the hole survives around the island


def test_holes_are_kept_where_external_contours_fill_them():
    mask = _mask(_two_holes)
    assert n_holes(mask) == 2
    ours = polygon_to_mask(mask_to_polygon(mask), (H, W))
    theirs = polygon_to_mask(np.concatenate(external_polygons(mask)) + 0.5, (H, W))
    assert n_holes(ours) == 2 and n_holes(theirs) == 0
    assert (theirs & ~mask).sum() > 100


def test_empty_mask_has_no_polygon():
    assert mask_to_polygon(np.zeros((H, W), dtype=bool)) is None
    assert mask_to_rings(np.zeros((H, W), dtype=bool)) == []


def test_bad_shape_names_the_problem():
    with pytest.raises(ValueError, match="2-D"):
        mask_to_rings(np.zeros((2, H, W), dtype=bool))


def test_normalise_clips_to_unit_square():
    out = normalise_xy(np.array([[-3.0, 5.0], [70.0, 50.0]]), (W, H))
    assert out.min() == 0.0 and out.max() == 1.0


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    blobs=st.integers(1, 4),
    cuts=st.integers(0, 4),
)
def test_random_masks_never_lose_a_pixel_and_single_parts_are_exact(seed, blobs, cuts):
    rng = np.random.default_rng(seed)
    m = np.zeros((H, W), dtype=np.uint8)
    for _ in range(blobs):
        cv2.ellipse(m, (int(rng.integers(0, W)), int(rng.integers(0, H))),
                    (int(rng.integers(1, 20)), int(rng.integers(1, 14))), float(rng.integers(0, 180)), 0, 360, 1, -1)
    for _ in range(cuts):
        cv2.circle(m, (int(rng.integers(0, W)), int(rng.integers(0, H))), int(rng.integers(1, 6)), 0, -1)
    mask = m.astype(bool)
    polygon = mask_to_polygon(mask)
    if not mask.any():
        assert polygon is None
        return
    back = polygon_to_mask(denormalise_xy(np.round(normalise_xy(polygon, (W, H)), 6), (W, H)), (H, W))
    assert not (mask & ~back).any()
    if n_parts(mask) == 1:
        assert np.array_equal(back, mask)


@pytest.mark.parametrize("draw", [d for _, d in EXACT_CASES] + [_two_parts, _island],
                         ids=[n for n, _ in EXACT_CASES] + ["two parts", "island in hole"])
def test_cropped_tracing_and_rasterising_equal_the_full_frame(draw):
    mask = _mask(draw)
    box = mask_to_xyxy(mask)
    full = mask_to_polygon(mask)
    assert np.array_equal(mask_to_polygon(mask, box), full)
    crop, (x0, y0) = polygon_to_crop(full, (H, W), box)
    whole = polygon_to_mask(full, (H, W))
    assert np.array_equal(whole[y0:y0 + crop.shape[0], x0:x0 + crop.shape[1]], crop)
    assert whole.sum() == crop.sum()  # nothing outside the window
