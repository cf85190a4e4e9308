"""Randomly initialised Florence-2 and SAM 2 folders, built offline (tests and benchmarks).

``save_florence(out, size="tiny"|"base")`` and ``save_sam2(out, size="tiny"|"hiera-tiny")``
write a ``save_pretrained`` folder (model, processor, tokenizer) that the same
``from_pretrained`` code a user runs loads. ``"base"`` / ``"hiera-tiny"`` use the full-size
architectures of ``florence-community/Florence-2-base`` and ``facebook/sam2.1-hiera-tiny``
(compute does not depend on weight values, so timings are representative); ``"tiny"`` is
small enough for unit tests on a CPU.

Notes from building these: transformers 5 builds an empty ``BartTokenizer`` from
vocab/merges files, so a byte-level BPE is trained with ``tokenizers`` and loaded with
``from_pretrained``; ``Florence2Processor`` needs ``post_processor_config`` to parse
``<loc_>`` boxes; a SAM 2 backbone stage must not start with a global-attention block; the
video model's memory path needs 64 memory channels and a hidden size above it (a
multiple of 64).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

LOC_BINS = 1000
POST_PROCESSOR_CONFIG = {
    "ocr": {"pattern": None, "area_threshold": 0.0},
    "phrase_grounding": {"banned_grounding_tokens": []},
    "pure_text": {}, "description_with_bboxes": {}, "description_with_polygons": {}, "polygons": {},
    "bboxes": {}, "description_with_bboxes_or_polygons": {}, "description_with_bboxes_or_polygons_v2": {},
}
_CORPUS = [
    "Locate surgical tools in the image.", "Locate the phrases in the caption: surgical tools",
    "surgical instrument needle driver grasper shaft jaw left right tool", "What does the image describe?",
]


def _tokenizer(out: Path):  # a transformers tokenizer
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, processors, trainers
    from transformers import AutoTokenizer, PreTrainedTokenizerFast

    bpe = Tokenizer(models.BPE(unk_token="<unk>"))
    bpe.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    bpe.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(vocab_size=400, special_tokens=["<s>", "<pad>", "</s>", "<unk>", "<mask>"],
                                  initial_alphabet=pre_tokenizers.ByteLevel.alphabet())
    bpe.train_from_iterator(_CORPUS * 20, trainer)
    bpe.post_processor = processors.ByteLevel(trim_offsets=False)
    out.mkdir(parents=True, exist_ok=True)
    bpe.save(str(out / "tokenizer.json"))
    tok = PreTrainedTokenizerFast(
        tokenizer_file=str(out / "tokenizer.json"), bos_token="<s>", eos_token="</s>", pad_token="<pad>",
        unk_token="<unk>", mask_token="<mask>", extra_special_tokens={"image_token": "<image>"},
    )
    tok.add_tokens([f"<loc_{i}>" for i in range(LOC_BINS)] + ["<od>", "</od>", "<poly>", "</poly>", "<sep>"])
    tok.save_pretrained(out)
    return AutoTokenizer.from_pretrained(out)


def florence_config(size: str, tokenizer):
    from transformers import Florence2Config

    ids = {"bos_token_id": tokenizer.bos_token_id, "eos_token_id": tokenizer.eos_token_id,
           "pad_token_id": tokenizer.pad_token_id, "decoder_start_token_id": tokenizer.eos_token_id,
           "forced_bos_token_id": tokenizer.bos_token_id}
    if size == "tiny":
        text = {"vocab_size": len(tokenizer), "max_position_embeddings": 128, "encoder_layers": 1,
                "decoder_layers": 1, "encoder_ffn_dim": 32, "decoder_ffn_dim": 32, "encoder_attention_heads": 2,
                "decoder_attention_heads": 2, "d_model": 32}
        vision = {"depths": [1, 1], "patch_size": [7, 3], "patch_stride": [4, 2], "patch_padding": [3, 1],
                  "patch_prenorm": [False, True], "embed_dim": [16, 32], "num_heads": [1, 2], "num_groups": [1, 2],
                  "window_size": 4, "projection_dim": 32, "drop_path_rate": 0.0}
    elif size == "base":  # florence-community/Florence-2-base: DaViT + BART-base, 0.23 B parameters
        text = {"vocab_size": max(51289, len(tokenizer)), "max_position_embeddings": 1024, "encoder_layers": 6,
                "decoder_layers": 6, "encoder_ffn_dim": 3072, "decoder_ffn_dim": 3072, "encoder_attention_heads": 12,
                "decoder_attention_heads": 12, "d_model": 768}
        vision = {"projection_dim": 768, "drop_path_rate": 0.0}
    else:
        raise ValueError(f"size must be 'tiny' or 'base', got {size!r}")
    return Florence2Config(text_config={"model_type": "bart", **text, **ids}, vision_config=vision,
                           image_token_id=tokenizer.image_token_id)


def save_florence(out: Path, *, size: str = "tiny", seed: int = 0, save_model: bool = True):
    """Write a Florence-2 folder; returns ``(model, processor)``.

    ``save_model=False`` writes only the processor and tokenizer (benchmarks keep the
    full-size model in memory instead of writing a gigabyte of random weights).
    """
    import torch
    from transformers import CLIPImageProcessor, Florence2ForConditionalGeneration, Florence2Processor

    out = Path(out)
    tok = _tokenizer(out)
    side = 64 if size == "tiny" else 768
    grid = side // (8 if size == "tiny" else 32)
    image = CLIPImageProcessor(size={"height": side, "width": side}, crop_size={"height": side, "width": side},
                               do_center_crop=False, image_mean=[0.485, 0.456, 0.406], image_std=[0.229, 0.224, 0.225])
    image.image_seq_length = grid * grid + 1
    processor = Florence2Processor(image_processor=image, tokenizer=tok, post_processor_config=POST_PROCESSOR_CONFIG)
    torch.manual_seed(seed)
    model = Florence2ForConditionalGeneration(florence_config(size, tok)).eval()
    if save_model:
        model.save_pretrained(out)
    processor.save_pretrained(out)
    return model, processor


def box_answer(boxes_xyxy: Sequence[Sequence[float]], size_wh: tuple[int, int], label: str = "surgical tools") -> str:
    """Florence-2's answer text for boxes (``label<loc_x0><loc_y0><loc_x1><loc_y1>`` each)."""
    w, h = size_wh
    parts = []
    for x0, y0, x1, y1 in boxes_xyxy:
        q = [min(int(v / s * LOC_BINS), LOC_BINS - 1) for v, s in ((x0, w), (y0, h), (x1, w), (y1, h))]
        parts.append(label + "".join(f"<loc_{v}>" for v in q))
    return "".join(parts)


def teach_florence(out: Path, frames_rgb: Sequence[np.ndarray], answer: str, *, prompt: str = "surgical tools",
                   steps: int = 120, lr: float = 4e-3) -> None:
    """Overfit the tiny model in ``out`` to answer ``answer`` for any frame, and save it.

    Random weights answer nothing parseable; a few optimiser steps make the tiny model
    emit fixed boxes, so the whole box → mask → tip path runs in tests.
    """
    import torch
    from transformers import Florence2ForConditionalGeneration, Florence2Processor

    processor = Florence2Processor.from_pretrained(out)
    model = Florence2ForConditionalGeneration.from_pretrained(out)
    tok = processor.tokenizer
    target = tok(answer, add_special_tokens=False, return_tensors="pt").input_ids
    target = torch.cat([torch.tensor([[tok.bos_token_id]]), target, torch.tensor([[tok.eos_token_id]])], 1)
    frames = list(frames_rgb)
    inputs = processor(text=["<OPEN_VOCABULARY_DETECTION>" + prompt] * len(frames), images=frames, return_tensors="pt")
    torch.manual_seed(0)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    model.train()
    for _ in range(steps):
        loss = model(**inputs, labels=target.repeat(len(frames), 1)).loss
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    model.save_pretrained(out)


def sam2_config(size: str):
    from transformers import Sam2VideoConfig

    if size == "hiera-tiny":  # facebook/sam2.1-hiera-tiny
        return Sam2VideoConfig()
    if size != "tiny":
        raise ValueError(f"size must be 'tiny' or 'hiera-tiny', got {size!r}")
    hidden = 128
    backbone = {"model_type": "sam2_hiera_det_model", "hidden_size": 16, "num_attention_heads": 1,
                "image_size": [128, 128], "blocks_per_stage": [1, 1, 2, 1], "embed_dim_per_stage": [16, 32, 64, 128],
                "num_attention_heads_per_stage": [1, 1, 2, 2], "window_size_per_stage": [8, 4, 4, 2],
                "global_attention_blocks": [3], "window_positional_embedding_background_size": [4, 4]}
    vision = {"model_type": "sam2_vision_model", "backbone_config": backbone, "backbone_channel_list": [128, 64, 32, 16],
              "backbone_feature_sizes": [[32, 32], [16, 16], [8, 8]], "fpn_hidden_size": hidden}
    return Sam2VideoConfig(
        vision_config=vision,
        prompt_encoder_config={"hidden_size": hidden, "image_size": 128, "patch_size": 16, "mask_input_channels": 8},
        mask_decoder_config={"hidden_size": hidden, "mlp_dim": 128, "num_attention_heads": 2, "iou_head_hidden_dim": 32},
        image_size=128, memory_attention_hidden_size=hidden, memory_attention_num_layers=1,
        memory_attention_feed_forward_hidden_size=128, memory_attention_rope_feat_sizes=[8, 8],
        memory_encoder_hidden_size=hidden, memory_encoder_output_channels=64, mask_downsampler_embed_dim=hidden,
        memory_fuser_embed_dim=hidden, memory_fuser_intermediate_dim=128, memory_fuser_num_layers=1, num_maskmem=3,
        max_object_pointers_in_encoder=4,
    )


def save_sam2(out: Path, *, size: str = "tiny", seed: int = 0, save_model: bool = True):
    """Write a SAM 2 (video) folder that loads as ``Sam2Model`` and ``Sam2VideoModel``."""
    import torch
    from transformers import Sam2ImageProcessor, Sam2VideoModel, Sam2VideoProcessor
    from transformers.models.sam2_video.video_processing_sam2_video import Sam2VideoVideoProcessor

    side = 128 if size == "tiny" else 1024
    torch.manual_seed(seed)
    model = Sam2VideoModel(sam2_config(size)).eval()
    processor = Sam2VideoProcessor(
        image_processor=Sam2ImageProcessor(size={"height": side, "width": side},
                                           mask_size={"height": side // 4, "width": side // 4}),
        video_processor=Sam2VideoVideoProcessor(size={"height": side, "width": side}),
    )
    if save_model:
        model.save_pretrained(out)
    processor.save_pretrained(out)
    return model, processor
