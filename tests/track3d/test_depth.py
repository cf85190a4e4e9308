"""Depth backends: a tiny random Depth Anything through the real loader, the cache, Metric3D."""

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner
from sqlalchemy import func, select

from labeltool.cli import cli
from labeltool.store.models import DepthCache
from labeltool.track3d.camera import Intrinsics
from labeltool.track3d.depth import build_depth
from labeltool.track3d.depth.base import DepthError, FrameRef
from labeltool.track3d.depth.cache import decode_map, encode_map
from labeltool.track3d.depth.metric3d import Metric3D, input_size_for, postprocess, preprocess


def invoke(url, *args):
    return CliRunner().invoke(cli, ["--db", url, "evaluate", *args], catch_exceptions=False)


def test_tiny_depth_anything_runs_once_then_the_cache_serves_it(ingested_store, synth_dir, tiny_depth_dir, tmp_path):
    model = tmp_path / "model"
    shutil.copytree(tiny_depth_dir, model)
    args = ["--labels", "gt", "--gt-dir", str(synth_dir), "--depth", "depth-anything", "--depth-model", str(model),
            "--camera", "paper", "--fit-scope", "video", "--fit-frames", "12", "--no-plots", "--device", "cpu"]
    first = invoke(ingested_store.url, "--out", str(tmp_path / "a"), *args)
    assert first.exit_code == 0, first.output
    report_a = json.loads((tmp_path / "a" / "metrics.json").read_text())
    depth = report_a["depth"]
    assert depth["cache_key"] == f"depth-anything:{model.resolve()}" and depth["metric"] is False
    assert depth["computed"] == depth["frames"] > 60 and depth["cached"] == 0
    rows = ingested_store.read(lambda s: s.execute(select(DepthCache.height, DepthCache.width, func.count())
                                                   .group_by(DepthCache.height, DepthCache.width)).all())
    assert rows == [(240, 320, depth["frames"])]  # half-size float16 maps, one per frame with a tip
    # Relative depth from random weights: the fit still runs, the errors are just large.
    assert report_a["sources"][0]["summary"]["both"]["n_points"] > 60
    assert report_a["sources"][0]["summary"]["both"]["tapvid3d"]["n_points"] > 60  # GT depth gives the radii

    for weights in model.glob("*.safetensors"):
        weights.unlink()  # a second evaluation must not need the weights
    again = invoke(ingested_store.url, "--out", str(tmp_path / "b"), *args)
    assert again.exit_code == 0, again.output
    report_b = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert report_b["depth"]["cached"] == depth["frames"] and report_b["depth"]["computed"] == 0
    assert report_b["sources"][0]["summary"] == report_a["sources"][0]["summary"]


def test_relative_depth_is_refused_in_pinhole_mode(ingested_store, synth_dir, tiny_depth_dir, tmp_path):
    r = invoke(ingested_store.url, "--out", str(tmp_path / "o"), "--labels", "gt", "--gt-dir", str(synth_dir),
               "--depth", "depth-anything", "--depth-model", str(tiny_depth_dir), "--camera", "pinhole")
    assert r.exit_code == 1 and "is relative; use --camera paper or a metric model" in r.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "name, model, message",
    [
        ("metric3d", "/nonexistent/Metric3D", "Metric3D repo /nonexistent/Metric3D not found (no hubconf.py there)"),
        ("metric3d", "./Metric3D:metric3d_vit_large", "clone it on a machine with internet"),
        ("depth-anything", "nobody/no-such-depth-model", "cannot find depth model 'nobody/no-such-depth-model'"),
        ("depth-anything", "/nonexistent/model-dir", "no config.json there"),
        ("gt", None, "pass --gt-dir DATASET_DIR"),
    ],
)
def test_backends_that_cannot_be_built_say_how_to_fix_it(name, model, message):
    with pytest.raises(DepthError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build_depth(name, model=model)


def test_metric3d_hub_ids_pre_and_post_processing():
    backend = Metric3D("yvanyin/metric3d:metric3d_convnext_large")
    assert (backend.repo, backend.entry, backend.source) == ("yvanyin/metric3d", "metric3d_convnext_large", "github")
    assert backend.input_hw == (544, 1216) and input_size_for("metric3d_vit_small") == (616, 1064)
    rgb = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    x, pad = preprocess(rgb, (616, 1064))
    assert x.shape == (3, 616, 1064) and x.dtype == np.float32
    assert pad[0] + pad[1] == 616 - 480 * 616 // 480 and pad[2] + pad[3] == 1064 - int(640 * 616 / 480)
    assert np.allclose(x[:, 0, 0], 0.0) or pad[0] == 0  # padding is the mean colour: 0 after normalising
    ramp = np.tile(np.linspace(1.0, 2.0, 1064, dtype=np.float32), (616, 1))
    back = postprocess(ramp, pad, (640, 480))
    assert back.shape == (480, 640) and back[:, 0].mean() < back[:, -1].mean()
    frame = FrameRef(1, "v", 0, 0, (640, 480), Intrinsics(700.0, 700.0, 320.0, 240.0, (640, 480)))
    assert backend.postscale(frame) == pytest.approx(700.0 * min(544 / 480, 1216 / 640) / 1000.0)
    assert backend.postscale(FrameRef(1, "v", 0, 0, (640, 480))) == 1.0


def test_cached_maps_round_trip_in_float16_at_the_cache_scale():
    depth = np.linspace(0.1, 0.2, 480 * 640, dtype=np.float32).reshape(480, 640)
    h, w, blob = encode_map(depth, 0.5)
    assert (h, w, len(blob)) == (240, 320, 240 * 320 * 2)
    back = decode_map(h, w, blob, (640, 480))
    assert back.shape == (480, 640) and np.abs(back - depth).max() < 2e-4
