"""Fixtures of the 3D evaluation tests: a tiny random depth model on disk, GT labels in a store."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import func, select

from labeltool.record import TOOLS, LabelRecord, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import apply_proposal, save_label
from labeltool.store.models import Frame, Run, Video
from labeltool.synth import load_ground_truth


@pytest.fixture(scope="session")
def tiny_depth_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A randomly initialised Depth Anything (relative) + its image processor, save_pretrained."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config, DPTImageProcessor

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


def gt_records(store: Store, synth_dir: Path, *, tip_noise_px: float = 0.0, seed: int = 0,
               tools: tuple[str, ...] = TOOLS):
    """``(frame_id, LabelRecord)`` for every stored frame and tool, from the synthetic ground truth."""
    rng = np.random.default_rng(seed)
    rows = store.read(lambda s: [(f.id, f.source_index, v.name, v.width, v.height)
                                 for v in s.scalars(select(Video).order_by(Video.name)) for f in v.frames])
    truths: dict[str, object] = {}
    for frame_id, src, name, w, h in rows:
        truth = truths.setdefault(name, load_ground_truth(synth_dir, name))
        for k, tool in enumerate(TOOLS):
            if tool not in tools:
                continue
            mask = truth.mask(src, k)
            if truth.visible[src, k]:
                tip = np.clip(truth.tip_xy[src, k] + rng.normal(0.0, tip_noise_px, 2), 0, [w - 1, h - 1])
                rec = LabelRecord.from_mask(mask, tool=tool, tip_xy=tuple(tip), visible=True)
            else:
                rec = LabelRecord.from_mask(mask, tool=tool, tip_xy=None, visible=False)
            yield frame_id, rec


def store_gt_labels(store: Store, synth_dir: Path, *, status: LabelStatus = LabelStatus.ACCEPTED, **kw) -> int:
    """Save ground-truth tips as curated lane-0 labels; returns how many were written."""
    items = [(fid, rec.with_changes(status=status, source="human")) for fid, rec in gt_records(store, synth_dir, **kw)]

    def write(session) -> None:  # noqa: ANN001
        for fid, rec in items:
            save_label(session, rec, frame_id=fid, expected_version=0, user_id=None, action=status.value)

    store.write(write)
    return len(items)


def store_gt_run(store: Store, synth_dir: Path, *, proposer: str = "noisy-gt", **kw) -> int:
    """A proposer run whose proposals are the ground truth with tip noise; returns the run id."""
    items = list(gt_records(store, synth_dir, **kw))

    def write(session) -> int:  # noqa: ANN001
        run = Run(proposer=proposer, code_version="test", params={"tip_noise_px": kw.get("tip_noise_px", 0.0)},
                  status="finished")
        session.add(run)
        session.flush()
        for fid, rec in items:
            apply_proposal(session, rec.with_changes(source=proposer, score=0.9), frame_id=fid, run_id=run.id)
        run.frames_done = len({fid for fid, _ in items})
        return run.id

    return store.write(write)


@pytest.fixture
def store_path(ingested_store: Store) -> str:
    """The ingested store's URL (CLI tests open it themselves)."""
    return ingested_store.url


def frame_count(store: Store) -> int:
    return int(store.read(lambda s: s.scalar(select(func.count()).select_from(Frame))))
