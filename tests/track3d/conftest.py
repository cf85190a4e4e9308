"""Fixtures of the 3D evaluation tests: a tiny random depth model on disk (GT labels: builders.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from labeltool.store import Store


@pytest.fixture(scope="session")
def tiny_depth_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A randomly initialised Depth Anything (relative) + its image processor, save_pretrained."""
    import torch
    from transformers import (
        DepthAnythingConfig,
        DepthAnythingForDepthEstimation,
        Dinov2Config,
        DPTImageProcessor,
    )

    out = tmp_path_factory.mktemp("tiny-depth-anything")
    backbone = Dinov2Config(
        hidden_size=32, num_hidden_layers=2, num_attention_heads=2, intermediate_size=64, image_size=56,
        patch_size=14, out_indices=[1, 2], reshape_hidden_states=False, initializer_range=0.2,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone, reassemble_hidden_size=32, neck_hidden_sizes=[16, 32], reassemble_factors=[2, 1],
        fusion_hidden_size=16, head_hidden_size=8, patch_size=14, depth_estimation_type="relative",
        initializer_range=0.2,  # wide enough that random weights give a depth map that varies
    )
    torch.manual_seed(0)
    model = DepthAnythingForDepthEstimation(config)
    with torch.no_grad():  # keep the final ReLU off its flat zero region, so depth varies everywhere
        model.head.conv2.bias.fill_(1.0)
        model.head.conv3.weight.abs_()
        model.head.conv3.bias.fill_(0.5)
    model.save_pretrained(out)
    DPTImageProcessor(
        size={"height": 56, "width": 56}, keep_aspect_ratio=True, ensure_multiple_of=14, do_rescale=True,
        do_normalize=True, image_mean=[0.485, 0.456, 0.406], image_std=[0.229, 0.224, 0.225], resample=3,
    ).save_pretrained(out)
    return out


@pytest.fixture
def store_path(ingested_store: Store) -> str:
    """The ingested store's URL (CLI tests open it themselves)."""
    return ingested_store.url
