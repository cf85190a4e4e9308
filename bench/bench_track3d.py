"""3D evaluation: frames/s of `evaluate` with cached vs freshly computed depth, the scoring
core alone, the report, and Depth Anything V2-Small (full-size architecture, random
weights) seconds per frame on CPU, and on a GPU when one is present."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import Row, median, time_calls

N_VIDEOS, DURATION_S = 2, 3.0


def _tiny_model(out: Path) -> None:
    import torch
    from transformers import (
        DepthAnythingConfig,
        DepthAnythingForDepthEstimation,
        Dinov2Config,
        DPTImageProcessor,
    )

    backbone = Dinov2Config(hidden_size=32, num_hidden_layers=2, num_attention_heads=2, intermediate_size=64,
                            image_size=56, patch_size=14, out_indices=[1, 2], reshape_hidden_states=False,
                            initializer_range=0.2)
    config = DepthAnythingConfig(backbone_config=backbone, reassemble_hidden_size=32, neck_hidden_sizes=[16, 32],
                                 reassemble_factors=[2, 1], fusion_hidden_size=16, head_hidden_size=8,
                                 initializer_range=0.2)
    torch.manual_seed(0)
    DepthAnythingForDepthEstimation(config).save_pretrained(out)
    DPTImageProcessor(size={"height": 56, "width": 56}, keep_aspect_ratio=True, ensure_multiple_of=14).save_pretrained(out)


def depth_anything_v2_small(device: str, n_frames: int = 2) -> float:
    """Median seconds per 640x480 frame (preprocess + forward + resize back), random weights."""
    import torch
    from transformers import (
        DepthAnythingConfig,
        DepthAnythingForDepthEstimation,
        Dinov2Config,
        DPTImageProcessor,
    )

    backbone = Dinov2Config(hidden_size=384, num_hidden_layers=12, num_attention_heads=6, image_size=518,
                            patch_size=14, out_indices=[3, 6, 9, 12], reshape_hidden_states=False)
    config = DepthAnythingConfig(backbone_config=backbone, reassemble_hidden_size=384,
                                 neck_hidden_sizes=[48, 96, 192, 384], fusion_hidden_size=64, head_hidden_size=32)
    net = DepthAnythingForDepthEstimation(config).to(device).eval()
    proc = DPTImageProcessor(size={"height": 518, "width": 518}, keep_aspect_ratio=True, ensure_multiple_of=14,
                             resample=3, image_mean=[0.485, 0.456, 0.406], image_std=[0.229, 0.224, 0.225])
    rgb = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)

    def one() -> None:
        inputs = proc(images=[rgb], return_tensors="pt").to(device)
        with torch.inference_mode():
            out = net(**inputs)
        proc.post_process_depth_estimation(out, target_sizes=[(480, 640)])[0]["predicted_depth"].cpu()
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    return median(time_calls(one, repeat=n_frames, warmup=1))


def run() -> list[Row]:
    import torch

    from labeltool.ingest import ingest_path
    from labeltool.store import Store
    from labeltool.synth import generate_dataset
    from labeltool.track3d.evaluate import EvalOptions, evaluate
    from labeltool.track3d.report import save_report

    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        data = tmp_path / "data"
        generate_dataset(data, n_videos=N_VIDEOS, seed=7, duration_s=DURATION_S)
        store = Store.open(f"sqlite:///{tmp_path / 'store.db'}")
        assert ingest_path(store, data).ok
        model = tmp_path / "tiny"
        _tiny_model(model)
        common = dict(labels=["gt"], gt_dir=data, fit_frames=20, fit_scope="video", device="cpu")
        n_frames = N_VIDEOS * int(DURATION_S * 15)

        def eval_with(**kw) -> float:
            t0 = time.perf_counter()
            evaluate(store, EvalOptions(**{**common, **kw}))
            return time.perf_counter() - t0

        fresh = [eval_with(depth="depth-anything", depth_model=str(model), camera="paper", recompute_depth=True)
                 for _ in range(2)]
        cached = [eval_with(depth="depth-anything", depth_model=str(model), camera="paper") for _ in range(3)]
        oracle = [eval_with(depth="gt-tip", camera="pinhole") for _ in range(3)]
        ev = evaluate(store, EvalOptions(**common, depth="gt", camera="pinhole"))
        report_s = median(time_calls(lambda: save_report(ev, tmp_path / "report"), repeat=3, warmup=0))
        n_plots = 2 * N_VIDEOS
        store.close()
        shutil.rmtree(model)
    note = f"{N_VIDEOS} synthetic videos x {DURATION_S:g} s at 15 fps ({n_frames} frames), 2 tools"
    rows += [
        Row("track3d", "evaluate, depth from the cache", n_frames / median(cached), "frames/s",
            baseline=n_frames / median(fresh), baseline_name="depth recomputed (tiny model)", note=note),
        Row("track3d", "evaluate, gt-tip oracle (fit + metrics only)", n_frames / median(oracle), "frames/s", note=note),
        Row("track3d", f"report: json + md + csv + {n_plots} plots", report_s, "s"),
    ]
    cpu = depth_anything_v2_small("cpu")
    rows.append(Row("track3d", "Depth Anything V2-Small arch, random weights, CPU", cpu * 1000, "ms/frame",
                    note=f"640x480 -> 518 px input, batch 1, {torch.get_num_threads()} threads; "
                         "paper: Metric3D 28.2 ms on an A100"))
    if torch.cuda.is_available():
        gpu = depth_anything_v2_small("cuda", n_frames=20)
        rows.append(Row("track3d", f"Depth Anything V2-Small arch, {torch.cuda.get_device_name(0)}", gpu * 1000,
                        "ms/frame", baseline=cpu * 1000, baseline_name="same on CPU",
                        note="batch 1, fp32, preprocessing on the CPU included"))
    return rows
