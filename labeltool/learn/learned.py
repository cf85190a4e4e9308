"""``--kind learned``: train the compact segmenter on the curated frames, score it, serialise it.

Defaults chosen by measurement (docs/propose.md, ``python -m bench learn``): work size
320x240, 224x168 training crops, batch 8, :data:`DEFAULT_STEPS` steps, torch on every core
the machine gives it; the background channel is off by default (``--background`` turns it
on). Background images, when used, are per video: the temporal median of frames sampled
evenly over the whole video, read from the store.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm import tqdm

from labeltool.learn import service
from labeltool.learn.checkpoint import checkpoint_bytes
from labeltool.learn.features import (
    background_difference,
    background_indices,
    coverage,
    label_map,
    loss_weights,
    median_background,
    to_work,
    work_xy,
)
from labeltool.learn.predict import Segmenter
from labeltool.learn.refine import learn_tip_offset, tip_offset_of
from labeltool.learn.tips import tip_heatmaps
from labeltool.learn.train import TrainConfig, TrainFrame, train_net
from labeltool.learn.validation import score_predictions
from labeltool.propose.tips import DEFAULT_TIP_RULE, REFERENCE_WIDTH
from labeltool.record import TOOLS
from labeltool.store import Store

DEFAULT_STEPS = 300
TIP_GATE_PX = 6.0  # a model tip farther than this from the curated one (640 px wide) is a miss


def video_backgrounds(store: Store, videos: list[service.VideoFacts], work_wh: tuple[int, int]) -> dict[str, np.ndarray]:
    """``{video: (h, w, 3) uint8}`` temporal-median backgrounds at the work size."""

    def read(session):
        out = {}
        for v in videos:
            ids = service.frame_ids_at(session, v.id, background_indices(v.frame_count))
            images = service.frame_images(session, list(ids.values()))
            out[v.name] = median_background(to_work(images[i], work_wh) for i in ids.values())
        return out

    return store.read(read)


def train_frames(data, cfg: TrainConfig, backgrounds: dict[str, np.ndarray]) -> list[TrainFrame]:
    out = []
    for fid in data.split.train:
        f = data.frame(fid)
        work = to_work(data.images[fid], cfg.work_wh)
        masks = {t: (None if f.labels[t].is_empty else f.labels[t].mask) for t in TOOLS}
        bg = background_difference(work, backgrounds[f.video]) if cfg.background else None
        cover = coverage(masks, cfg.work_wh)
        labels = label_map(masks, cfg.work_wh, cover)
        size_wh = (data.images[fid].shape[1], data.images[fid].shape[0])
        tips = [work_xy(r.tip_xy, size_wh, cfg.work_wh) if r.visible and r.tip_xy is not None and not r.is_empty
                else None for r in (f.labels[t] for t in TOOLS)]
        weight = loss_weights(labels, tips, tool_weight=cfg.tool_weight, tip_weight=cfg.tip_weight,
                              tip_radius_px=cfg.tip_radius_px)
        tipmap = tip_heatmaps(tips, cfg.work_wh) if cfg.tip_head else None
        out.append(TrainFrame(rgb=work, labels=labels, background=bg, weight=weight, video=f.video,
                              frame_index=f.frame_index, cover=cover if cfg.soft_labels else None, tipmap=tipmap))
    return out


def learned_tip_offset(segmenter: Segmenter, data, backgrounds: dict[str, np.ndarray]) -> tuple[float, float]:
    """The offset from the tip the trained model gives on each curated training frame to the tip
    the resident set there, along and across the tool's axis (median,
    :func:`~labeltool.learn.refine.learn_tip_offset`): the residents' tip convention and where the
    model's masks end at the jaws, in one number. A model tip more than :data:`TIP_GATE_PX` off is
    a miss, not an offset, and is left out."""
    offsets = []
    for fid in data.split.train:
        f = data.frame(fid)
        pred = segmenter.predict(data.images[fid], backgrounds.get(f.video))
        gate_px = TIP_GATE_PX * data.images[fid].shape[1] / REFERENCE_WIDTH
        for tool, r in f.labels.items():
            p = pred[tool]
            if r.is_empty or not r.visible or r.tip_xy is None or p.mask is None or p.tip_xy is None:
                continue
            if np.hypot(p.tip_xy[0] - r.tip_xy[0], p.tip_xy[1] - r.tip_xy[1]) > gate_px:
                continue
            off = tip_offset_of(p.mask, tool, p.tip_xy, r.tip_xy)
            if off is not None:
                offsets.append(off)
    return learn_tip_offset(offsets)


def predictions(segmenter: Segmenter, data, frame_ids: list[int], backgrounds: dict[str, np.ndarray]) -> list:
    """``(prediction, truth)`` pairs for :func:`score_predictions`."""
    pairs = []
    for fid in frame_ids:
        f = data.frame(fid)
        pred = segmenter.predict(data.images[fid], backgrounds.get(f.video))
        pairs.append(({t: (p.mask, p.tip_xy) for t, p in pred.items()}, f.labels))
    return pairs


def train_learned(data, options, store: Store) -> tuple[bytes, dict[str, Any], dict[str, Any]]:
    """``(checkpoint bytes, params, validation)`` for :func:`labeltool.learn.pipeline.train_model`."""
    cfg = TrainConfig(steps=options.steps or DEFAULT_STEPS, seed=options.seed,
                      background=bool(options.background), threads=options.threads)
    needed = {data.frame(i).video for i in (*data.split.train, *data.split.held_out, *data.split.unseen)}
    backgrounds = video_backgrounds(store, [data.videos[n] for n in sorted(needed)], cfg.work_wh) if cfg.background else {}
    frames = train_frames(data, cfg, backgrounds)
    bar = tqdm(total=cfg.steps, desc="train learned", unit="step", disable=not options.progress)
    try:
        net, report = train_net(frames, cfg, on_step=lambda step, loss: (bar.update(1), bar.set_postfix(loss=f"{loss:.3f}")))
    finally:
        bar.close()
    segmenter = Segmenter(net, work_wh=cfg.work_wh, background=cfg.background, size_wh=data.size_wh)
    # the tip head learns the residents' tips itself; the offset corrects the mask rule's
    offset = (0.0, 0.0) if net.config.tips else learned_tip_offset(segmenter, data, backgrounds)
    segmenter.tip_offset = offset
    validation = score_predictions({
        "seen": predictions(segmenter, data, data.split.held_out, backgrounds),
        "unseen": predictions(segmenter, data, data.split.unseen, backgrounds),
    })
    params = {**cfg.to_dict(), "val_fraction": options.val_fraction, "train_steps_done": report.steps,
              "final_loss": round(report.final_loss, 4), "tip_offset_px": list(offset)}
    blob = checkpoint_bytes(net, work_wh=cfg.work_wh, background=cfg.background, size_wh=data.size_wh,
                            extra={"train_frames": len(frames), "tip_offset_px": list(offset),
                                   "tip_rule": DEFAULT_TIP_RULE})
    return blob, params, validation
