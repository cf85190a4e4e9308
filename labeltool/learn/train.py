"""Training the learned proposer's network from curated frames (CPU, seconds to a minute).

:func:`train_net` takes :class:`TrainFrame` samples (work-size image, optional background
channel, class map) and a :class:`TrainConfig`; it returns the trained :class:`ToolNet`
and what happened (steps, seconds, final loss). Deterministic for a seed and thread count:
the sample order, the augmentation and the initial weights all come from ``seed``.

Each step draws ``batch_size`` frames (with replacement, each tool-bearing frame as likely
as any), redraws their augmentation (:mod:`labeltool.learn.augment`), takes a random
``crop_wh`` window of each (cheaper steps; the position channels are cropped with the image,
so the network still knows where in the frame a pixel is) and minimises cross-entropy plus
a soft Dice loss on the two tool classes (tools cover a few percent of the frame). AdamW,
one-cycle learning rate.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from labeltool.learn.augment import AugmentConfig, augment
from labeltool.learn.features import DEFAULT_WORK_WH, input_array, position_channels
from labeltool.learn.net import N_CLASSES, NetConfig, ToolNet


@dataclass(frozen=True)
class TrainFrame:
    """One curated frame at the work size."""

    rgb: np.ndarray                 # (h, w, 3) uint8
    labels: np.ndarray              # (h, w) uint8: 0 background, 1 left, 2 right
    background: np.ndarray | None   # (h, w) float32 in [0, 1], or None
    weight: np.ndarray | None = None  # (h, w) float32 loss weights (features.loss_weights), None: all 1
    video: str = ""
    frame_index: int = -1


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 300
    batch_size: int = 8
    lr: float = 4e-3
    weight_decay: float = 1e-4
    dice_weight: float = 1.0
    tool_weight: float = 3.0        # loss weight of a tool pixel (background: 1)
    tip_weight: float = 5.0         # added within tip_radius_px of a curated tip
    tip_radius_px: float = 10.0     # at the work size (20 px in a 640x480 frame)
    crop_wh: tuple[int, int] = (224, 168)
    work_wh: tuple[int, int] = DEFAULT_WORK_WH
    background: bool = False
    widths: tuple[int, int, int, int] = (16, 32, 64, 96)
    full_res: int = 8
    seed: int = 0
    threads: int | None = None      # torch threads while training (None: leave as is)
    max_seconds: float | None = None  # stop early after this long (a safety cap, not the plan)

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


@dataclass
class TrainReport:
    steps: int = 0
    seconds: float = 0.0
    final_loss: float = float("nan")
    losses: list[float] = field(default_factory=list)
    stopped_early: bool = False


def _batch(rng: np.random.Generator, frames: Sequence[TrainFrame], cfg: TrainConfig, aug: AugmentConfig):
    import torch

    xs, ys, ws = [], [], []
    pos = position_channels(cfg.work_wh)
    for i in rng.integers(0, len(frames), size=cfg.batch_size):
        f = frames[int(i)]
        s = augment(rng, f.rgb, f.background if cfg.background else None, f.labels, cfg.crop_wh, aug,
                    weight=f.weight if f.weight is not None else np.ones(f.labels.shape, np.float32))
        x = input_array(s.rgb, s.background)
        h, w = s.labels.shape
        x0, y0 = s.offset_xy
        x[3:5] = pos[:, y0:y0 + h, x0:x0 + w]  # where the crop lies in the work image
        xs.append(x)
        ys.append(s.labels)
        ws.append(s.weight)
    return (torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys).astype(np.int64)),
            torch.from_numpy(np.stack(ws)))


def _loss(logits, target, weight, dice_weight: float):
    from torch.nn import functional as F

    ce = (F.cross_entropy(logits, target, reduction="none") * weight).sum() / weight.sum()
    if dice_weight <= 0:
        return ce
    prob = logits.softmax(1)
    onehot = F.one_hot(target, N_CLASSES).permute(0, 3, 1, 2).to(prob.dtype)
    inter = (prob[:, 1:] * onehot[:, 1:]).sum((0, 2, 3))
    denom = prob[:, 1:].sum((0, 2, 3)) + onehot[:, 1:].sum((0, 2, 3))
    dice = 1.0 - (2.0 * inter + 1.0) / (denom + 1.0)
    return ce + dice_weight * dice.mean()


def train_net(
    frames: Sequence[TrainFrame],
    cfg: TrainConfig = TrainConfig(),
    *,
    augment_cfg: AugmentConfig | None = None,
    on_step: Callable[[int, float], None] | None = None,
) -> tuple[ToolNet, TrainReport]:
    """Train a fresh :class:`ToolNet` on ``frames``; ``on_step(step, loss)`` after each step."""
    import torch

    if not frames:
        raise ValueError("no training frames")
    threads = torch.get_num_threads()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    try:
        torch.manual_seed(cfg.seed)
        rng = np.random.default_rng(cfg.seed)
        from labeltool.learn.features import in_channels

        net = ToolNet(NetConfig(in_channels=in_channels(cfg.background), widths=cfg.widths, full_res=cfg.full_res))
        net = net.to(memory_format=torch.channels_last).train()
        opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.steps, pct_start=0.15)
        report = TrainReport()
        t0 = time.perf_counter()
        for step in range(cfg.steps):
            x, y, weight = _batch(rng, frames, cfg, augment_cfg or AugmentConfig())
            loss = _loss(net(x.contiguous(memory_format=torch.channels_last)), y, weight, cfg.dice_weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            value = float(loss.detach())
            report.losses.append(value)
            report.steps = step + 1
            if on_step is not None:
                on_step(step + 1, value)
            if cfg.max_seconds is not None and time.perf_counter() - t0 > cfg.max_seconds:
                report.stopped_early = True
                break
        report.seconds = time.perf_counter() - t0
        report.final_loss = float(np.mean(report.losses[-20:]))
        net.eval()
        return net, report
    finally:
        torch.set_num_threads(threads)
