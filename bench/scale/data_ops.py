"""The scaling table's data operations: ingest, propose, export (and the common route), evaluate.

- **ingest**: N new Knot-Tying trials of :data:`~bench.scale.ops.INGEST_SECONDS` (MJPG AVI at
  30 fps from the pool's frames, their kinematics files and meta file: the JIGSAWS layout)
  into the store of N Suturing videos; the baseline is raw OpenCV decode + resize of the same
  files in the same process (before and after; their mean);
- **propose**: ``labeltool propose --proposer classical`` resumes the store's classical run,
  so it proposes exactly the new Knot-Tying frames (and checks every other video is done);
- **export**: ``export yolo`` and ``export coco`` of every lane-0 label
  (``--include-proposed --split-all train --no-images``), and the common route on the same
  labels (COCO JSON with outer-contour polygons, then ultralytics' ``convert_coco``), its
  fidelity read back on every 20th image;
- **evaluate**: ``evaluate --labels accepted --fit-frames 200`` over every video, Depth Anything maps
  from the depth cache.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from bench.scale.builder import pool_walk, trials
from bench.scale.ops import INGEST_SECONDS, Measured, measured
from bench.scale.pool import FramePool, cache_root, source_key

COMMON_FIDELITY_EVERY = 20
FIT_FRAMES = 200  # evaluate --fit-frames (the smallest store has ~450 labelled frames per tool)


def knot_tying(pool: FramePool, n: int) -> Path:
    """A JIGSAWS Knot_Tying folder of ``n`` short trials (cached; files shared between sizes)."""
    from labeltool.synth.jigsaws_writer import MjpgWriter, kinematics_text, meta_line

    base = cache_root() / f"ingest-{source_key(Path(__file__), Path(__file__).with_name('pool.py'))}"
    every = base / "all" / "Knot_Tying"
    names = trials(n, task="Knot_Tying")
    n_src = int(INGEST_SECONDS * 30)
    for i, (name, _surgeon, _skill) in enumerate(names):
        video = every / "video" / f"{name}_capture1.avi"
        if video.is_file():
            continue
        (every / "video").mkdir(parents=True, exist_ok=True)
        (every / "kinematics" / "AllGestures").mkdir(parents=True, exist_ok=True)
        walk = pool_walk(pool, i + 3, n_src)
        tmp = video.with_suffix(".tmp.avi")
        with MjpgWriter(tmp, 30.0, pool.size_wh, 95) as writer:
            for p in walk:
                writer.write(pool.bgr(int(p)))
        kin = every / "kinematics" / "AllGestures" / f"{name}.txt"
        kin.write_text(kinematics_text(pool.kinematics[walk]))
        os.replace(tmp, video)
    rng = np.random.default_rng(5)
    lines = [meta_line(name, skill, [int(v) for v in rng.integers(1, 6, 6)]) for name, _s, skill in trials(39, "Knot_Tying")]
    (every / "meta_file_Knot_Tying.txt").write_text("".join(lines))
    folder = base / str(n) / "Knot_Tying"
    if not folder.is_dir():
        tmp = folder.with_name("tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        for sub in ("video", "kinematics/AllGestures"):
            (tmp / sub).mkdir(parents=True)
        for name, _s, _k in names:
            os.link(every / "video" / f"{name}_capture1.avi", tmp / "video" / f"{name}_capture1.avi")
            os.link(every / "kinematics" / "AllGestures" / f"{name}.txt", tmp / "kinematics" / "AllGestures" / f"{name}.txt")
        shutil.copyfile(every / "meta_file_Knot_Tying.txt", tmp / "meta_file_Knot_Tying.txt")
        os.replace(tmp, folder)
    return folder


def ingest_op(store, pool: FramePool, n: int) -> Measured:
    import time

    from bench.bench_ingest import _raw_decode
    from labeltool.ingest import ingest_path

    folder = knot_tying(pool, n)
    paths = sorted((folder / "video").glob("*.avi"))
    t0 = time.perf_counter()
    frames = _raw_decode(paths)
    raw = [time.perf_counter() - t0]
    m, summary = measured("ingest", lambda: ingest_path(store, folder.parent))
    assert summary.ok and len(summary.added) == n, summary.lines()
    t0 = time.perf_counter()
    _raw_decode(paths)
    raw.append(time.perf_counter() - t0)
    m.extra.update(source_frames=frames, videos=n, frames_per_s=round(frames / m.seconds, 1),
                   raw_s=round(sum(raw) / 2, 3), ratio_vs_raw=round(sum(raw) / 2 / m.seconds, 3))
    return m


def propose_op(store, n_new_frames: int) -> Measured:
    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer

    proposer = build_proposer("classical")
    m, summary = measured("propose --proposer classical", lambda: run_proposer(store, proposer))
    assert summary.resumed and summary.frames_done == n_new_frames, summary.lines()
    m.extra.update(frames=summary.frames_done, frames_per_s=round(summary.frames_per_s, 1),
                   frames_skipped=summary.frames_skipped)
    return m


def export_ops(store, work: Path, *, common_route: bool) -> list[Measured]:
    from bench.bench_export import _common_route, _fidelity
    from labeltool.export import ExportFilters, ExportOptions, export_dataset

    filters = ExportFilters(include_proposed=True, split_all="train")
    options = ExportOptions(images=False, force=True, overwrite=True)
    out = []
    for fmt in ("yolo", "coco"):
        target = work / f"export-{fmt}"
        m, result = measured(f"export {fmt}", lambda fmt=fmt, target=target: export_dataset(
            store, target, fmt=fmt, filters=filters, options=options))
        n = result.manifest["counts"]["instances"]
        fid = result.fidelity
        m.extra.update(instances=n, instances_per_s=round(n / m.seconds, 1), min_iou=round(fid.min_iou, 4),
                       median_iou=round(fid.median_iou, 4), below_0_9=len(fid.below()))
        out.append(m)
        shutil.rmtree(target, ignore_errors=True)
    if common_route:
        target = work / "export-common"
        shutil.rmtree(target, ignore_errors=True)
        m, labels_dir = measured("export: common route (COCO + convert_coco)", lambda: _common_route(
            store, target, images=False, filters=filters))
        n = out[0].extra["instances"]
        ious = _fidelity(store, lambda i: labels_dir / f"{i.stem}.txt", set(), filters=filters,
                         every=COMMON_FIDELITY_EVERY)["all masks"]
        m.extra.update(instances=n, instances_per_s=round(n / m.seconds, 1), min_iou=round(min(ious), 4),
                       median_iou=round(float(np.median(ious)), 4), fidelity_sample=len(ious))
        out[0].extra["vs_common_route"] = round(out[0].extra["instances_per_s"] / m.extra["instances_per_s"], 3)
        out[0].extra["vs_common_route_cpu"] = round(m.extra["cpu_s"] / out[0].extra["cpu_s"], 3)
        out.append(m)
        shutil.rmtree(target, ignore_errors=True)
    return out


def evaluate_op(store, depth_model_dir: str) -> Measured:
    from labeltool.track3d.evaluate import EvalOptions, evaluate

    opts = EvalOptions(labels=["accepted"], depth="depth-anything", depth_model=depth_model_dir, camera="paper",
                       device="cpu", fit_frames=FIT_FRAMES)
    m, ev = measured("evaluate (depth from the cache)", lambda: evaluate(store, opts))
    info = ev.depth_info
    assert info["computed"] == 0, info  # every map came from the cache
    m.extra.update(frames=info["frames"], frames_per_s=round(info["frames"] / m.seconds, 1))
    return m
