"""The classical proposer's static model: field of view, background, paused tools (pure)."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.propose.background import build_background, entry_edge, field_of_view
from labeltool.propose.base import sample_indices

H, W = 120, 160


def _circle(radius: float) -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:W]
    return np.hypot(xx - W / 2, yy - H / 2) < radius


@pytest.mark.parametrize(
    ("p90", "kind"),
    [
        # 16:9 in 4:3: black bars of 15 rows top and bottom
        (np.pad(np.full((90, W), 120.0), ((15, 15), (0, 0))), "letterbox"),
        # a laparoscope's circular field, black outside
        (np.where(_circle(70), 120.0, 2.0), "circle"),
        # a circle that only cuts the corners
        (np.where(_circle(88), 120.0, 1.0), "circle"),
        # a dark bench with texture is not outside the field of view
        (np.r_[np.full((40, W), 22.0) + np.random.default_rng(0).uniform(0, 8, (40, W)), np.full((80, W), 150.0)], "full"),
        # dark corners that are not a circle (a dark top-left block)
        (np.where((np.mgrid[0:H, 0:W][0] < 30) & (np.mgrid[0:H, 0:W][1] < 50), 3.0, 130.0), "full"),
    ],
)
def test_field_of_view(p90, kind):
    found, valid = field_of_view(p90.astype(np.float32))
    assert found == kind
    if kind == "letterbox":
        assert not valid[:15].any() and not valid[-15:].any() and valid[15:-15].all()
    if kind == "circle":
        assert valid[H // 2, W // 2] and not valid[0, 0] and not valid[-1, -1]


def test_entry_edge_follows_the_field_of_view():
    valid = np.zeros((H, W), bool)
    valid[15:-15] = True
    edge = entry_edge(valid)
    assert edge[15:17].all() and edge[-17:-15].all()  # the rims of the bars
    assert edge[60, :2].all() and edge[60, -2:].all() and not edge[60, 2:-2].any()
    assert not (edge & ~valid).any()


def _scene(rng, n: int, parked_share: float) -> list[np.ndarray]:
    """A bright textured surface; a dark bar parked in ``parked_share`` of the frames, a
    dark square moving across in the others."""
    surface = (170 + rng.uniform(-8, 8, (H, W, 1))).repeat(3, axis=2)
    frames = []
    for i in range(n):
        f = surface.copy()
        if i < parked_share * n:
            f[50:60, 20:110] = 20  # the tool sits still
        x = int(10 + i * (W - 30) / n)
        f[90:105, x:x + 15] = 15  # moves on
        frames.append(np.clip(f + rng.normal(0, 2, f.shape), 0, 255).astype(np.uint8))
    return frames, surface


def test_background_is_the_surface_behind_moving_and_paused_tools():
    rng = np.random.default_rng(1)
    frames, surface = _scene(rng, 40, parked_share=0.7)
    bg = build_background(frames)
    assert bg.fov == "full" and bg.valid.all()
    assert np.abs(bg.rgb[95, 40] - surface[95, 40]).max() < 12  # the mover is gone
    # the bar sat there in 70 % of the frames: the median keeps it, the model does not
    assert np.median(np.stack(frames)[:, 55, 60].mean(axis=1)) < 40
    assert bg.rgb[55, 60].mean() > 120
    assert np.all(bg.noise >= 2.5) and bg.lo.shape == bg.hi.shape == (H, W, 3)


def test_background_needs_frames():
    with pytest.raises(ValueError, match="at least one frame"):
        build_background([])


@pytest.mark.parametrize(
    ("count", "size", "expect"),
    [
        (10, 4, [0, 3, 6, 9]),  # spread over the whole video, both ends included
        (3, 8, [0, 1, 2]),  # fewer frames than asked: all of them
        (0, 5, []),
        (100, 1, [0]),
    ],
)
def test_sample_indices(count, size, expect):
    assert sample_indices(count, size) == expect
