"""``labeltool train``: curated labels → a trained model → one registered row, or nothing.

Steps, shared by both kinds (:func:`train_model`):

1. read the curated frames (:mod:`labeltool.learn.service`) of the chosen videos and the
   others, and split them (:func:`~labeltool.learn.validation.holdout_split`);
2. train (``learned``: :mod:`labeltool.learn.train` in this process; ``yolo``:
   :mod:`labeltool.learn.yolo_train`, through the project's own exporter), outside any
   transaction;
3. score on the held-out and unseen frames;
4. register the complete weights and their provenance in **one** write transaction
   (:func:`labeltool.store.models_registry.register_model`). Killed before that commit, the
   store is exactly as it was; a rerun starts afresh.
"""

from __future__ import annotations

import getpass
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from labeltool.learn import service
from labeltool.learn.validation import Split, holdout_split
from labeltool.record import TOOLS
from labeltool.store import Store, StoreError
from labeltool.store.models_registry import MODEL_KINDS, ModelInfo, check_model_name, register_model

MIN_TRAIN_FRAMES = 1


class TrainError(StoreError):
    """Training cannot start or finish as asked; the message names the fix."""


@dataclass(frozen=True)
class TrainOptions:
    kind: str = "learned"
    videos: tuple[str, ...] = ()
    split: str | None = None
    name: str | None = None
    seed: int = 0
    val_fraction: float = 0.2
    progress: bool = False
    created_by: str | None = None
    # learned
    steps: int | None = None
    background: bool | None = None
    threads: int | None = None
    # yolo
    weights: str | None = None
    model_yaml: str = "yolo11n-seg.yaml"
    epochs: int = 50
    imgsz: int = 320
    device: str = "auto"
    batch: int = 8

    def __post_init__(self) -> None:
        if self.kind not in MODEL_KINDS:
            raise TrainError(f"--kind must be one of {', '.join(MODEL_KINDS)}, got {self.kind!r}")
        if self.name is not None:
            check_model_name(self.name)
        if self.weights is not None and not Path(self.weights).expanduser().is_file():
            raise TrainError(f"--weights {self.weights} does not exist; pass a local pretrained YOLO-seg .pt, "
                             "or leave --weights out to train from the model yaml")
        if self.weights is not None and self.kind != "yolo":
            raise TrainError("--weights is for --kind yolo; the learned model always trains from scratch")
        if not 0.0 <= self.val_fraction < 1.0:
            raise TrainError(f"the held-out fraction must lie in [0, 1), got {self.val_fraction}")


@dataclass
class CuratedData:
    """What a training run reads: the split, the curated labels and the frames' pixels."""

    split: Split
    frames: dict[int, service.CuratedFrame]
    images: dict[int, np.ndarray]
    videos: dict[str, service.VideoFacts]
    snapshot: dict[str, Any]
    size_wh: tuple[int, int]

    def frame(self, fid: int) -> service.CuratedFrame:
        return self.frames[fid]


@dataclass
class TrainResult:
    model: ModelInfo
    lines: list[str] = field(default_factory=list)


def _not_enough(options: TrainOptions, counts: dict[str, int], n: int) -> TrainError:
    have = ", ".join(f"{k} {v}" for k, v in counts.items()) or "no labels at all"
    where = f" in video(s) {', '.join(options.videos)}" if options.videos else (
        f" in split {options.split}" if options.split else "")
    return TrainError(
        f"not enough curated frames to train from{where}: {n} frame(s) have both tools accepted or marked "
        f"absent in lane 0 (need at least {MIN_TRAIN_FRAMES}; 5 per video give useful models; "
        f"lane-0 labels here: {have}); correct and accept frames in the editor (`labeltool serve`), "
        "or choose other videos with --videos"
    )


def load_curated(store: Store, options: TrainOptions) -> CuratedData:
    """The curated frames, their split and pixels (one read)."""

    def read(session):
        chosen = service.videos_facts(session, list(options.videos) or None, options.split)
        if not chosen:
            raise TrainError(f"no videos in split {options.split!r}; set splits with `labeltool sample` "
                             "or pass --videos A,B")
        everything = {v.name: v for v in service.videos_facts(session)}
        curated = service.curated_frames(session)
        train_names = {v.name for v in chosen}
        in_train = [f for f in curated if f.video in train_names]
        if len(in_train) < MIN_TRAIN_FRAMES:
            raise _not_enough(options, service.status_counts(session, [v.id for v in chosen]), len(in_train))
        sizes = {everything[f.video].size_wh for f in curated}
        main_size = everything[in_train[0].video].size_wh
        if len(sizes) > 1:  # train and score at one stored size only
            curated = [f for f in curated if everything[f.video].size_wh == main_size]
        by_video: dict[str, list[int]] = {}
        for f in curated:
            by_video.setdefault(f.video, []).append(f.frame_id)
        split = holdout_split(by_video, train_names, val_fraction=options.val_fraction, seed=options.seed)
        frames = {f.frame_id: f for f in curated}
        images = service.frame_images(session, sorted(frames))
        snap = service.snapshot([frames[i] for i in split.train], session)
        return CuratedData(split=split, frames=frames, images=images, videos=everything, snapshot=snap,
                           size_wh=main_size)

    return store.read(read)


def _score_lines(validation: dict) -> list[str]:
    out = []
    for group in ("seen", "unseen"):
        v = validation.get(group) or {}
        if v.get("frames"):
            iou, tip = v.get("iou_median"), v.get("tip_px_median")
            out.append(f"  {group:>6}: {v['frames']} frames, median IoU {iou if iou is not None else '-'}, "
                       f"median tip error {tip if tip is not None else '-'} px")
    return out or ["  no held-out curated frames to score on (curate more frames or another video)"]


def train_model(store: Store, options: TrainOptions) -> TrainResult:
    """Train a model of ``options.kind`` from the curated labels and register it."""
    from labeltool.propose.runner import code_version

    data = load_curated(store, options)
    t0 = time.perf_counter()
    if options.kind == "learned":
        from labeltool.learn.learned import train_learned

        weights, params, validation = train_learned(data, options, store)
    else:
        from labeltool.learn.yolo_train import train_yolo

        weights, params, validation = train_yolo(data, options, store)
    seconds = time.perf_counter() - t0
    snapshot = {**data.snapshot, "held_out_frames": len(data.split.held_out), "unseen_frames": len(data.split.unseen),
                "unseen_videos": sorted({data.frame(i).video for i in data.split.unseen})}
    created_by = options.created_by or _user()
    info = store.write(lambda s: register_model(
        s, kind=options.kind, weights=weights, size_wh=data.size_wh, code_version=code_version(),
        train_labels=snapshot, params=params, train_seconds=round(seconds, 2), validation=validation,
        name=options.name, created_by=created_by))
    lines = [f"registered model {info.id} {info.name!r} ({info.kind}): trained on {snapshot['frames']} curated frames "
             f"of {len(snapshot['videos'])} video(s) in {seconds:.1f} s ({info.weights_bytes / 1e6:.2f} MB)",
             "validation (curated frames not trained on):", *_score_lines(validation),
             f"propose with it: labeltool propose --proposer {info.kind} --model {info.name}"]
    return TrainResult(model=info, lines=lines)


def _user() -> str | None:
    try:
        return getpass.getuser()[:64]
    except (OSError, KeyError):
        return None


def truth_of(data: CuratedData, fid: int) -> dict:
    return {t: data.frame(fid).labels[t] for t in TOOLS}
