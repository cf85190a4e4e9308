"""UI fixtures: a tiny random SAM 2 model on disk (the populated store is tests/conftest.py's ``ui_store``)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def tiny_sam2_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A randomly initialised, very small SAM 2 image model saved with save_pretrained."""
    from transformers import Sam2Config, Sam2ImageProcessor, Sam2Model, Sam2Processor
    from transformers.models.sam2.configuration_sam2 import (
        Sam2HieraDetConfig,
        Sam2MaskDecoderConfig,
        Sam2PromptEncoderConfig,
        Sam2VisionConfig,
    )

    hiera = Sam2HieraDetConfig(
        hidden_size=16, embed_dim_per_stage=[16, 32, 64, 128], num_attention_heads_per_stage=[1, 1, 1, 1],
        blocks_per_stage=[1, 1, 2, 1], global_attention_blocks=[3], window_size_per_stage=[8, 4, 7, 7],
        image_size=[256, 256],
    )
    vision = Sam2VisionConfig(backbone_config=hiera, backbone_channel_list=[128, 64, 32, 16], fpn_hidden_size=32,
                              backbone_feature_sizes=[[64, 64], [32, 32], [16, 16]])
    config = Sam2Config(vision_config=vision, prompt_encoder_config=Sam2PromptEncoderConfig(hidden_size=32, image_size=256),
                        mask_decoder_config=Sam2MaskDecoderConfig(hidden_size=32))
    out = tmp_path_factory.mktemp("tiny-sam2")
    Sam2Model(config).eval().save_pretrained(out)
    Sam2Processor(image_processor=Sam2ImageProcessor(size={"height": 256, "width": 256})).save_pretrained(out)
    return out
