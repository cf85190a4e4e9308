"""Training the learned proposer's network from curated frames (CPU, seconds to a minute).

:func:`train_net` takes :class:`TrainFrame` samples (work-size image, optional background
channel, class map) and a :class:`TrainConfig`; it returns the trained :class:`ToolNet`
and what happened (steps, seconds, final loss). Deterministic for a seed and thread count:
the sample order, the augmentation and the initial weights all come from ``seed``.

Each step draws ``batch_size`` frames (with replacement, each tool-bearing frame as likely
as any), redraws their augmentation (:mod:`labeltool.learn.augment`), takes a ``crop_wh``
window of each (cheaper steps; the position channels are cropped with the image, so the
network still knows where in the frame a pixel is) — a share ``focus_p`` of them placed
around a random point of a tool's outline, where the few remaining errors of a model trained
on a few frames lie, the rest anywhere — and minimises cross-entropy plus a soft Dice loss on
the two tool classes (tools cover a few percent of the frame). The targets are **soft**
(``soft_labels``): each work-size pixel's share of tool area (:func:`~labeltool.learn.features.coverage`),
so the network learns where an outline lies between two work pixels instead of a class map
rounded to them. With ``tip_head`` two more outputs learn the curated tips as heatmaps
(:mod:`labeltool.learn.tips`, weighted ``tip_loss_weight``). AdamW, one-cycle learning rate.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from labeltool.learn.augment import AugmentConfig, augment
from labeltool.learn.features import DEFAULT_WORK_WH, input_array, position_channels, soft_targets
from labeltool.learn.net import N_CLASSES, NetConfig, ToolNet
from labeltool.learn.tips import tip_loss, tip_targets


@dataclass(frozen=True)
class TrainFrame:
    """One curated frame at the work size."""

    rgb: np.ndarray                 # (h, w, 3) uint8
    labels: np.ndarray              # (h, w) uint8: 0 background, 1 left, 2 right
    background: np.ndarray | None   # (h, w) float32 in [0, 1], or None
    weight: np.ndarray | None = None  # (h, w) float32 loss weights (features.loss_weights), None: all 1
    cover: np.ndarray | None = None   # (h, w, 2) float32 tool coverage (features.coverage), None: hard labels
    tipmap: np.ndarray | None = None  # (h, w, 2) float32 tip heatmaps (tips.tip_heatmaps), None: no tip head
    video: str = ""
    frame_index: int = -1


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 300
    batch_size: int = 8
    lr: float = 4e-3
    weight_decay: float = 1e-4
    dice_weight: float = 1.0
    tool_weight: float = 1.0        # loss weight of a tool pixel (background: 1; >1 fattens the masks)
    tip_weight: float = 5.0         # added within tip_radius_px of a curated tip
    tip_radius_px: float = 10.0     # at the work size (20 px in a 640x480 frame)
    crop_wh: tuple[int, int] = (224, 168)
    work_wh: tuple[int, int] = DEFAULT_WORK_WH
    background: bool = False
    widths: tuple[int, int, int, int] = (16, 32, 64, 96)
    full_res: int = 8
    seed: int = 0
    soft_labels: bool = True        # targets: each pixel's tool coverage (False: the 0/1/2 class map)
    tip_head: bool = True           # learn the tips as heatmaps (labeltool.learn.tips; False: from the masks)
    tip_loss_weight: float = 0.1
    focus_p: float = 0.5            # share of crops placed around a tool's outline (the rest anywhere)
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


def _outline_point(rng: np.random.Generator, labels: np.ndarray) -> tuple[float, float] | None:
    """A random pixel on a tool's outline in a class map (a tool pixel with another class beside
    it), ``None`` when the frame has no tool."""
    inner = labels[1:-1, 1:-1]
    edge = (inner > 0) & ((inner != labels[:-2, 1:-1]) | (inner != labels[2:, 1:-1]) | (inner != labels[1:-1, :-2])
                          | (inner != labels[1:-1, 2:]))
    ys, xs = np.nonzero(edge)
    if not len(xs):
        return None
    j = int(rng.integers(0, len(xs)))
    return float(xs[j] + 1), float(ys[j] + 1)


def _targets(frames: Sequence[TrainFrame], cfg: TrainConfig) -> tuple[bool, bool]:
    """``(soft, tips)``: whether this run trains on soft targets and a tip head (asked for in
    ``cfg`` and carried by every frame)."""
    return (cfg.soft_labels and all(f.cover is not None for f in frames),
            cfg.tip_head and all(f.tipmap is not None for f in frames))


def _batch(rng: np.random.Generator, frames: Sequence[TrainFrame], cfg: TrainConfig, aug: AugmentConfig):
    import torch

    xs, ys, ws, ts = [], [], [], []
    pos = position_channels(cfg.work_wh)
    soft, tips = _targets(frames, cfg)
    for i in rng.integers(0, len(frames), size=cfg.batch_size):
        f = frames[int(i)]
        focus = _outline_point(rng, f.labels) if cfg.focus_p > 0 and rng.random() < cfg.focus_p else None
        s = augment(rng, f.rgb, f.background if cfg.background else None, f.labels, cfg.crop_wh, aug,
                    weight=f.weight if f.weight is not None else np.ones(f.labels.shape, np.float32),
                    cover=f.cover if soft else None, tipmap=f.tipmap if tips else None, focus_xy=focus)
        x = input_array(s.rgb, s.background)
        h, w = s.labels.shape
        x0, y0 = s.offset_xy
        x[3:5] = pos[:, y0:y0 + h, x0:x0 + w]  # where the crop lies in the work image
        xs.append(x)
        ys.append(soft_targets(s.cover) if soft else s.labels)
        ws.append(s.weight)
        if tips:
            ts.append(s.tipmap)
    y = np.stack(ys)
    tip = None
    if tips:
        target, valid = tip_targets(np.stack(ts))
        tip = (torch.from_numpy(target), torch.from_numpy(valid.astype(np.float32)))
    return (torch.from_numpy(np.stack(xs)), torch.from_numpy(y if soft else y.astype(np.int64)),
            torch.from_numpy(np.stack(ws)), tip)


def _loss(logits, target, weight, dice_weight: float):
    """Weighted cross-entropy plus soft Dice on the tool classes; ``target`` is ``(N, h, w)``
    class indices or ``(N, 3, h, w)`` class probabilities (soft labels)."""
    from torch.nn import functional as F

    ce = (F.cross_entropy(logits, target, reduction="none") * weight).sum() / weight.sum()
    if dice_weight <= 0:
        return ce
    prob = logits.softmax(1)
    onehot = target if target.is_floating_point() else F.one_hot(target, N_CLASSES).permute(0, 3, 1, 2).to(prob.dtype)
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

        tips = 2 if _targets(frames, cfg)[1] else 0
        net = ToolNet(NetConfig(in_channels=in_channels(cfg.background), widths=cfg.widths, full_res=cfg.full_res,
                                tips=tips))
        net = net.to(memory_format=torch.channels_last).train()
        opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.steps, pct_start=0.15)
        report = TrainReport()
        t0 = time.perf_counter()
        for step in range(cfg.steps):
            x, y, weight, tip = _batch(rng, frames, cfg, augment_cfg or AugmentConfig())
            out = net(x.contiguous(memory_format=torch.channels_last))
            loss = _loss(out[:, :N_CLASSES], y, weight, cfg.dice_weight)
            if tip is not None:
                loss = loss + cfg.tip_loss_weight * tip_loss(out[:, N_CLASSES:], *tip)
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
