"""Frame statistics: the pure function, and the `jigsaws` preset inside the real JIGSAWS ranges."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.synth import REAL_RANGES, dataset_stats, frame_stats, generate_dataset
from labeltool.synth.stats import summarise, within_real_ranges

# Seed of the statistics test. The renderer was shaped on the statistics of seeds 0, 3,
# 7-10, 100-102, 200-201, 300-302 and 400-402; this one was first rendered by this test.
STATS_SEED = 12
STATS_VIDEOS = 24  # medians over many short trials: a trial's look is randomised


def test_frame_stats_of_a_known_frame():
    frame = np.zeros((48, 64, 3), np.uint8)
    frame[24:] = 255  # bottom half white, top half black (both grey: saturation 0)
    frame[24:30, :8] = (0, 0, 255)  # a small pure red patch (BGR), 48 pixels
    st = frame_stats(frame)
    assert st["dark_fraction_lt60"] == pytest.approx(0.5)
    assert st["bright_fraction_gt180"] == pytest.approx(0.5 - 48 / 3072)  # red is luminance 76
    assert st["low_saturation_fraction_lt40"] == pytest.approx(1 - 48 / 3072)
    assert st["saturated_fraction_ge60"] == pytest.approx(48 / 3072)
    assert st["luminance_grid_4x4"][:8] == [0.0] * 8 and st["luminance_grid_4x4"][-1] == 255.0
    assert st["hue_hist32_saturated"][0] == 1.0  # red: hue 0
    assert sum(st["luminance_hist32"]) == pytest.approx(1.0)


def test_summaries_are_medians_and_bad_input_is_named(tmp_path):
    rows = [{"a": 1.0, "h": [0.0, 1.0]}, {"a": 3.0, "h": [1.0, 1.0]}, {"a": 10.0, "h": [2.0, 0.0]}]
    assert summarise(rows) == {"frames": 3.0, "a": 3.0, "h": [1.0, 1.0]}
    with pytest.raises(ValueError, match="no frames"):
        summarise([])
    with pytest.raises(ValueError, match="uint8 BGR"):
        frame_stats(np.zeros((4, 4), np.uint8))
    with pytest.raises(FileNotFoundError, match="does not exist"):
        dataset_stats(tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError, match="no videos"):
        dataset_stats(tmp_path)


@pytest.fixture(scope="module")
def jigsaws_stats(tmp_path_factory):
    out = tmp_path_factory.mktemp("stats_jigsaws")
    generate_dataset(out, n_videos=STATS_VIDEOS, seed=STATS_SEED, duration_s=0.1, scene="jigsaws")
    return out, dataset_stats(out, every=1)


def test_jigsaws_preset_lands_inside_the_real_ranges(jigsaws_stats):
    """Dark-pixel fraction, luminance std, low-saturation and bright fractions (medians over
    frames) inside the medians measured on real JIGSAWS Suturing frames."""
    _, st = jigsaws_stats
    print({k: round(float(st[k]), 4) for k in REAL_RANGES})
    assert all(within_real_ranges(st).values()), {k: (float(st[k]), REAL_RANGES[k]) for k in REAL_RANGES}
    # The real 4x4 grid: dark top row, bright pad in the centre and at the bottom.
    grid = np.asarray(st["luminance_grid_4x4"]).reshape(4, 4)
    assert grid[0].max() < 60 and grid[1:, 1:3].min() > 120


def test_the_original_pad_look_is_far_outside_them(tmp_path):
    generate_dataset(tmp_path, n_videos=2, seed=STATS_SEED, duration_s=0.1, scene="pad")
    verdict = within_real_ranges(dataset_stats(tmp_path, every=1))
    assert not verdict["dark_fraction_lt60"] and not verdict["low_saturation_fraction_lt40"]


def test_cli_prints_the_statistics_next_to_the_real_ranges(jigsaws_stats, tmp_path):
    out, _ = jigsaws_stats
    result = CliRunner().invoke(cli, ["synth", "--stats", str(out)])
    assert result.exit_code == 0, result.output
    assert "dark_fraction_lt60" in result.output and "real JIGSAWS 0.38-0.42" in result.output
    assert result.output.count("inside") == len(REAL_RANGES)
    missing = CliRunner().invoke(cli, ["synth", "--stats", str(tmp_path / "none")])
    assert missing.exit_code == 1 and "does not exist" in missing.output
