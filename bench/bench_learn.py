"""Learning curve of the learned proposer vs `classical` and a random-forest baseline (and YOLO).

``python -m bench learn`` (also part of ``make bench``). A synthetic JIGSAWS-look scene
(the ``jigsaws`` preset where the renderer has it) of **blind seed** :data:`SEED`, never looked
at while the learned proposer was developed (that was seed 100): 5 videos of
:data:`DURATION_S` s, ingested into a real store. For k = 1, 3, 5, 10, 20 curated frames per
video (evenly spread; the ground truth stands in for a resident's corrections) in the first
3 videos, ``labeltool train --kind learned`` (the product path, default settings) trains a
model, and the ``learned`` proposer runs into the store on one core. Scored on the same
evaluation frames for every method: every 4th frame of the 3 videos that was not curated
("seen videos") and every 4th frame of the 2 other videos ("unseen videos"):

- median mask IoU per tool (tools with >= 50 px) and median tip error (visible tips), pooled
  over both tools; the union of both tools' masks against the union of the truth (binary);
- ``classical`` on the same frames (it needs no curated frames);
- the baseline: a scikit-learn ``RandomForestClassifier`` (50 trees, depth 16) per pixel on
  ``skimage.feature.multiscale_basic_features`` of the RGB and Lab channels at 320x240, tool
  vs background, trained on up to 20,000 class-balanced pixels per curated frame (100,000 in
  all, :mod:`bench.learn_baseline`); its
  connected parts go left or right by the side of the frame their centre lies on;
- ``--kind yolo`` (yolo11n-seg from the yaml, imgsz 192, 40 epochs, CPU) at k = 5 and 20, when
  ultralytics is installed (``BENCH_LEARN_YOLO_K``, ``_EPOCHS``, ``_IMGSZ``; ``BENCH_LEARN_K=``
  empty runs YOLO alone);
- speed: training wall and CPU seconds, ``Segmenter.predict`` frames/s on one torch and
  OpenCV thread (by wall and by CPU time), the learned proposer end to end into the store.
"""

from __future__ import annotations

import inspect
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import Row

SEED = int(os.environ.get("BENCH_LEARN_SEED", "4711"))  # blind; development used seed 100
DURATION_S = 4.0
N_VIDEOS, N_TRAIN = 5, 3
KS = tuple(int(k) for k in os.environ.get("BENCH_LEARN_K", "1,3,5,10,20").split(",") if k)
YOLO_KS = tuple(int(k) for k in os.environ.get("BENCH_LEARN_YOLO_K", "5,20").split(",") if k)
YOLO_EPOCHS = int(os.environ.get("BENCH_LEARN_YOLO_EPOCHS", "40"))
YOLO_IMGSZ = int(os.environ.get("BENCH_LEARN_YOLO_IMGSZ", "192"))
THREADS = int(os.environ.get("BENCH_LEARN_THREADS", "0")) or None  # torch threads while training (None: all)
SCENE = "jigsaws"
EVAL_EVERY = 4


def _generate(out: Path) -> str:
    from labeltool.synth import generate_dataset

    kwargs = {"scene": SCENE} if "scene" in inspect.signature(generate_dataset).parameters else {}
    generate_dataset(out, n_videos=N_VIDEOS, seed=SEED, duration_s=DURATION_S, **kwargs)
    return kwargs.get("scene", "default (no presets in this renderer)")


def _curated_indices(n: int, k: int) -> list[int]:
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, k + 2)[1:-1]}) if k < n else list(range(n))


class Scene:
    """The bench store, its ground truth and the evaluation frames."""

    def __init__(self, tmp: Path) -> None:
        from labeltool.ingest import ingest_path
        from labeltool.store import Store
        from labeltool.store.videos import list_videos
        from labeltool.synth import load_ground_truth

        self.scene = _generate(tmp / "data")
        self.url = f"sqlite:///{tmp / 'bench.db'}"
        self.store = Store.open(self.url)
        assert ingest_path(self.store, tmp / "data").ok
        self.videos = self.store.read(lambda s: [(v.id, v.name, [(f.id, f.index, f.source_index) for f in v.frames])
                                                 for v in list_videos(s)])
        self.gt = {name: load_ground_truth(tmp / "data", name) for _, name, _ in self.videos}
        self.train_names = [name for _, name, _ in self.videos[:N_TRAIN]]

    def truth(self, name: str, source_index: int) -> dict[str, tuple[np.ndarray, tuple | None]]:
        gt = self.gt[name]
        out = {}
        for k, tool in enumerate(("left", "right")):
            tip = tuple(gt.tip_xy[source_index, k]) if gt.visible[source_index, k] else None
            out[tool] = (gt.mask(source_index, k), tip)
        return out

    def curate(self, k: int) -> dict[str, list[int]]:
        """Replace the store's curated labels by ground truth on k frames per training video."""
        from sqlalchemy import delete

        from labeltool.store.labels import save_label
        from labeltool.store.models import Label, Model

        chosen = {}

        def write(session) -> None:
            session.execute(delete(Label).where(Label.lane == 0, Label.source == "human"))
            session.execute(delete(Model))
            for _vid, name, frames in self.videos[:N_TRAIN]:
                idx = _curated_indices(len(frames), k)
                chosen[name] = idx
                for j in idx:
                    fid, _, src = frames[j]
                    for t in range(2):
                        rec = self.gt[name].label_record(src, t)
                        existing = session.scalar(select_label(fid, rec.tool))
                        if existing is not None:
                            session.delete(existing)
                            session.flush()
                        save_label(session, rec, frame_id=fid, expected_version=0, user_id=None, action="accept")

        def select_label(fid: int, tool: str):
            from sqlalchemy import select

            return select(Label).where(Label.frame_id == fid, Label.tool == tool, Label.lane == 0)

        self.store.write(write)
        return chosen

    def eval_frames(self, curated: dict[str, list[int]]) -> dict[str, list[tuple[str, int, int, int]]]:
        """``{"seen" | "unseen": [(video, frame_id, index, source_index)]}``."""
        out = {"seen": [], "unseen": []}
        for _, name, frames in self.videos:
            skip = set(curated.get(name, []))
            group = "seen" if name in self.train_names else "unseen"
            out[group] += [(name, fid, j, src) for j, (fid, _, src) in enumerate(frames)
                           if j % EVAL_EVERY == EVAL_EVERY // 2 and j not in skip]
        return out


def _errors(pred: dict, truth: dict) -> tuple[list[float], list[float], float, list[bool]]:
    """Per-tool IoUs and tip errors, the binary IoU, and per tool whether it passes the effort
    policy's accept bar (IoU >= 0.95 and tip <= 3 px: bench.effort_policy) with no edit."""
    from bench.effort_policy import IOU_OK, TIP_OK_PX
    from labeltool.masks import mask_iou

    ious, tips, passes = [], [], []
    for tool, (mask, tip) in truth.items():
        pmask, ptip = pred.get(tool, (None, None))
        pmask = pmask if pmask is not None else np.zeros_like(mask)
        iou = mask_iou(pmask, mask)
        if mask.sum() >= 50:
            ious.append(iou)
        err = None
        if tip is not None:
            err = float("inf") if ptip is None else float(np.hypot(ptip[0] - tip[0], ptip[1] - tip[1]))
            tips.append(err)
        if mask.sum() >= 50:
            passes.append(iou >= IOU_OK and (err is None or err <= TIP_OK_PX))
    union_t = truth["left"][0] | truth["right"][0]
    union_p = np.zeros_like(union_t)
    for tool in ("left", "right"):
        if pred.get(tool, (None, None))[0] is not None:
            union_p |= pred[tool][0]
    return ious, tips, mask_iou(union_p, union_t), passes


def _score(scene: Scene, frames: list, predict) -> dict:
    ious, tips, binary, passes = [], [], [], []
    for name, fid, j, src in frames:
        a, b, c, d = _errors(predict(name, fid, j), scene.truth(name, src))
        ious += a
        tips += b
        binary.append(c)
        passes += d
    return {"iou": float(np.median(ious)), "tip": float(np.median(tips)), "binary": float(np.median(binary)),
            "n": len(frames), "pass_pct": 100.0 * float(np.mean(passes)) if passes else 0.0}


def _plain_predictions(scene: Scene, model_id: int):
    """The same model without the full-resolution refinement (no flip averaging, bilinear
    upsampling, no learned tip offset): what the refinement adds, on the same weights."""
    from labeltool.learn.checkpoint import load_segmenter
    from labeltool.store.models_registry import model_weights
    from labeltool.store.videos import frame_rgb

    seg = load_segmenter(scene.store.read(lambda s: model_weights(s, model_id)))
    seg.flip, seg.guided_radius_px, seg.tip_offset = False, 0, (0.0, 0.0)

    def predict(name, fid, j):
        pred = seg.predict(scene.store.read(lambda s: frame_rgb(s, fid)))
        return {t: (p.mask, p.tip_xy) for t, p in pred.items()}

    return predict


def _stored_predictions(scene: Scene, run_id: int):
    from sqlalchemy import select

    from labeltool.record import LabelRecord
    from labeltool.store.models import Proposal

    rows = scene.store.read(lambda s: list(s.execute(select(Proposal.frame_id, Proposal.payload)
                                                     .where(Proposal.run_id == run_id))))
    out: dict[int, dict] = {}
    for fid, payload in rows:
        rec = LabelRecord.from_payload(payload)
        out.setdefault(fid, {})[rec.tool] = (None if rec.is_empty else rec.mask, rec.tip_xy)
    return lambda name, fid, j: out[fid]


def _run_proposer(scene: Scene, name: str, **options) -> tuple[int, float]:
    import cv2
    import torch

    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer

    threads, cv_threads = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    try:
        proposer = build_proposer(name, **options)
        summary = run_proposer(scene.store, proposer, new_run=True)
    finally:
        torch.set_num_threads(threads)
        cv2.setNumThreads(cv_threads)
    return summary.run_id, summary.frames_per_s


def run() -> list[Row]:
    from bench.learn_baseline import _CACHE, ForestBaseline

    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        scene = Scene(Path(tmp))
        where = f"scene {scene.scene}, blind seed {SEED}"
        classical_run, classical_fps = _run_proposer(scene, "classical")
        classical = _stored_predictions(scene, classical_run)
        for k in KS:
            rows += _point(scene, k, classical, ForestBaseline, where)
        rows.append(Row("learn", "classical end to end into the store (1 core)", classical_fps, "frames/s",
                        note=where))
        _CACHE.clear()
        if 5 in KS and os.environ.get("BENCH_LEARN_BACKGROUND", "1") == "1":
            rows += _background_row(scene, 5, where)
        rows += _yolo_rows(scene, where)
        scene.store.close()
    return rows


def _point(scene: Scene, k: int, classical, forest_cls, where: str) -> list[Row]:
    from bench.learn_baseline import cached_features
    from labeltool.learn import TrainOptions, train_model
    from labeltool.store.videos import frame_rgb

    curated = scene.curate(k)
    frames = scene.eval_frames(curated)
    t0, c0 = time.perf_counter(), time.process_time()
    model = train_model(scene.store, TrainOptions(kind="learned", videos=tuple(scene.train_names), val_fraction=0.0,
                                                  threads=THREADS)).model
    train_s, train_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    run_id, fps = _run_proposer(scene, "learned", model=model.id, store=scene.store)
    learned = _stored_predictions(scene, run_id)
    predict_fps, predict_cpu_fps = _segmenter_fps(scene, model.id, frames["unseen"])
    forest = forest_cls.train(scene, curated)
    image = lambda fid: scene.store.read(lambda s: frame_rgb(s, fid))  # noqa: E731
    rf_predict = lambda name, fid, j: forest.predict(cached_features(fid, image), (480, 640))  # noqa: E731
    plain = _plain_predictions(scene, model.id)
    rows = []
    for group in ("seen", "unseen"):
        L, C, R, P = (_score(scene, frames[group], p) for p in (learned, classical, rf_predict, plain))
        label = "other frames of the curated videos" if group == "seen" else "unseen videos"
        rows += [
            Row("learn", f"k={k}: learned median IoU, {label}", L["iou"], "IoU", baseline=R["iou"],
                baseline_name="RF baseline", note=f"classical {C['iou']:.3f}; {L['n']} frames; {where}"),
            Row("learn", f"k={k}: learned tools passing IoU >= 0.95 and tip <= 3 px, {label}", L["pass_pct"], "%",
                note=f"without the refinement (same weights): {P['pass_pct']:.1f} %, IoU {P['iou']:.3f}, "
                     f"tip {P['tip']:.2f} px; RF {R['pass_pct']:.1f} %, classical {C['pass_pct']:.1f} %"),
            Row("learn", f"k={k}: learned median tip error, {label}", L["tip"], "px", baseline=R["tip"],
                baseline_name="RF baseline", note=f"classical {C['tip']:.2f} px"),
            Row("learn", f"k={k}: learned binary IoU (both tools), {label}", L["binary"], "IoU", baseline=R["binary"],
                baseline_name="RF baseline", note=f"classical {C['binary']:.3f}"),
        ]
    rows += [Row("learn", f"k={k}: labeltool train --kind learned", train_s, "s", baseline=forest.train_s,
                 baseline_name="RF fit", note=f"{model.train_labels['frames']} curated frames, target <= 90 s; "
                                              f"{train_cpu_s:.0f} CPU s (all threads), {THREADS or 'all'} threads"),
             Row("learn", f"k={k}: learned inference, one 640x480 frame to masks, tips, scores (1 core)",
                 predict_fps, "frames/s", note=f"target >= 20; Segmenter.predict, median of the frames; "
                                               f"by CPU time {predict_cpu_fps:.1f} frames/s"),
             Row("learn", f"k={k}: learned end to end into the store (1 core)", fps, "frames/s",
                 note="decode, predict, flags, SQLite writes")]
    _show(rows)
    return rows


def _segmenter_fps(scene: Scene, model_id: int, frames: list) -> tuple[float, float]:
    """Frames/s of :meth:`Segmenter.predict` alone on one torch and OpenCV thread, by the
    median wall time and by the median CPU time per frame (on a shared machine the CPU time
    is the figure of an idle core)."""
    import cv2
    import torch

    from labeltool.learn.checkpoint import load_segmenter
    from labeltool.store.models_registry import model_weights
    from labeltool.store.videos import frame_rgb

    segmenter = load_segmenter(scene.store.read(lambda s: model_weights(s, model_id)))
    images = [scene.store.read(lambda s, fid=fid: frame_rgb(s, fid)) for _, fid, _, _ in frames[:40]]
    threads, cv_threads = torch.get_num_threads(), cv2.getNumThreads()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    try:
        segmenter.predict(images[0])  # warm-up
        times, cpu = [], []
        for rgb in images:
            t0, c0 = time.perf_counter(), time.process_time()
            segmenter.predict(rgb)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
    finally:
        torch.set_num_threads(threads)
        cv2.setNumThreads(cv_threads)
    return 1.0 / float(np.median(times)), 1.0 / max(1e-6, float(np.median(cpu)))


def _show(rows: list[Row]) -> None:
    """Each learning-curve point as soon as it is measured (the table comes at the end)."""
    import sys

    from bench.common import format_table

    print(format_table(rows), file=sys.stderr, flush=True)


def _yolo_rows(scene: Scene, where: str) -> list[Row]:
    try:
        import ultralytics  # noqa: F401
    except ImportError:
        return []
    from labeltool.learn import TrainOptions, train_model

    rows = []
    for k in YOLO_KS:
        curated = scene.curate(k)
        frames = scene.eval_frames(curated)
        t0 = time.perf_counter()
        model = train_model(scene.store, TrainOptions(kind="yolo", videos=tuple(scene.train_names), val_fraction=0.0,
                                                      epochs=YOLO_EPOCHS, imgsz=YOLO_IMGSZ, device="cpu")).model
        train_s = time.perf_counter() - t0
        run_id, fps = _run_proposer(scene, "yolo", model=model.id, store=scene.store, device="cpu")
        pred = _stored_predictions(scene, run_id)
        for group in ("seen", "unseen"):
            s = _score(scene, frames[group], pred)
            rows.append(Row("learn", f"k={k}: yolo11n-seg median IoU / tip px, {group}", s["iou"], "IoU",
                            note=f"tip {s['tip']:.2f} px, binary {s['binary']:.3f}; imgsz {YOLO_IMGSZ}, "
                                 f"{YOLO_EPOCHS} epochs from scratch; {where}"))
        rows.append(Row("learn", f"k={k}: labeltool train --kind yolo", train_s, "s", note=f"{fps:.1f} frames/s propose"))
        _show(rows[-3:])
    return rows


def _background_row(scene: Scene, k: int, where: str) -> list[Row]:
    """The optional background channel, measured once (k = 5) against the default."""
    from labeltool.learn import TrainOptions, train_model

    curated = scene.curate(k)
    frames = scene.eval_frames(curated)
    model = train_model(scene.store, TrainOptions(kind="learned", videos=tuple(scene.train_names), val_fraction=0.0,
                                                  background=True)).model
    run_id, _ = _run_proposer(scene, "learned", model=model.id, store=scene.store)
    pred = _stored_predictions(scene, run_id)
    return [Row("learn", f"k={k}: learned --background median IoU, {group}", _score(scene, frames[group], pred)["iou"],
                "IoU", note=f"temporal-median background channel; {where}") for group in ("seen", "unseen")]
