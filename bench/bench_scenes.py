"""Accuracy per scene preset, on blind seeds: every proposer that runs here x every preset.

For each preset (``jigsaws``, ``tissue``, ``boxtrainer``, ``pad``) two 12-second trials of
seed ``BLIND_SEED`` are rendered at 15 fps (what the store keeps), ingested into a real
SQLite store and proposed with ``run_proposer``; the stored labels are compared with the
ground-truth sidecar:

- mask IoU per tool, median and 5th percentile (the bad tail; frames where the tool has at
  least 50 visible pixels);
- tip error per tool in pixels, median and p95 (frames where the tip is visible; a missing
  tip counts as the frame diagonal);
- missed share: frames with the tool present (>= 50 pixels) and no proposal; hallucinated
  share: frames with the tool absent (no pixel) and a proposal.

``BLIND_SEED`` was written down before the background-model proposer was developed (on
seeds 31-35) and rendered only to produce these figures. ``florence-sam2`` and ``yolo`` are
listed as not available when no weights can be loaded (no hub access, nothing cached, no
``--weights``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from bench.common import Row, percentile

BLIND_SEED = 8101
SCENES = ("jigsaws", "tissue", "boxtrainer", "pad")
TRIALS, SECONDS, FPS = 2, 12.0, 15.0
MIN_PIXELS = 50
DIAGONAL = float(np.hypot(640, 480))


def _scores(store, data: Path) -> dict:
    """Per tool: IoUs, tip errors and the missed / hallucinated counts of the store's labels."""
    from labeltool.masks import mask_iou
    from labeltool.store.labels import get_label
    from labeltool.store.videos import list_videos
    from labeltool.synth import load_ground_truth

    out = {t: {"iou": [], "tip": [], "present": 0, "missed": 0, "absent": 0, "hallucinated": 0} for t in ("left", "right")}
    videos = store.read(lambda s: [(v.name, [(f.id, f.source_index) for f in v.frames]) for v in list_videos(s)])
    for name, frames in videos:
        gt = load_ground_truth(data, name)
        for fid, src in frames:
            labels = store.read(lambda s, fid=fid: {t: get_label(s, fid, t) for t in ("left", "right")})
            for k, tool in enumerate(("left", "right")):
                truth, rec, r = gt.mask(src, k), labels[tool], out[tool]
                n = int(truth.sum())
                if n >= MIN_PIXELS:
                    r["present"] += 1
                    r["missed"] += int(rec.is_empty)
                    r["iou"].append(mask_iou(rec.mask, truth))
                elif n == 0:
                    r["absent"] += 1
                    r["hallucinated"] += int(not rec.is_empty)
                if gt.visible[src, k]:
                    r["tip"].append(DIAGONAL if rec.tip_xy is None else
                                    float(np.hypot(*(np.asarray(rec.tip_xy) - gt.tip_xy[src, k]))))
    return out


def _scene_rows(root: Path, scene: str) -> list[Row]:
    from labeltool.ingest import ingest_path
    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer
    from labeltool.store import Store
    from labeltool.synth import generate_dataset

    data = root / scene
    generate_dataset(data, n_videos=TRIALS, seed=BLIND_SEED, duration_s=SECONDS, fps=FPS, scene=scene)
    store = Store.open(f"sqlite:///{root / f'{scene}.db'}")
    try:
        assert ingest_path(store, data).ok
        summary = run_proposer(store, build_proposer("classical"))
        scores = _scores(store, data)
    finally:
        store.close()
    rows = []
    for tool, r in scores.items():
        iou, tip = r["iou"], r["tip"]
        miss = f"{r['missed'] / r['present']:.1%}" if r["present"] else "n/a"
        hall = f"{r['hallucinated'] / r['absent']:.0%} of {r['absent']} absent" if r["absent"] else "never absent"
        rows.append(Row("accuracy", f"classical {scene} {tool}: mask IoU median", float(np.median(iou)), "",
                        note=f"p5 {percentile(iou, 5):.3f}; {len(iou)} frames; blind seed {BLIND_SEED}"))
        rows.append(Row("accuracy", f"classical {scene} {tool}: tip error median", float(np.median(tip)), "px",
                        note=f"p95 {percentile(tip, 95):.1f} px; missed {miss}; hallucinated {hall}"))
    rows.append(Row("accuracy", f"classical {scene}: end to end", summary.frames_per_s, "frames/s",
                    note=f"{summary.frames_done} frames incl. the background model"))
    return rows


def _unavailable() -> list[Row]:
    from labeltool.propose.hub import ProposerError
    from labeltool.propose.registry import build_proposer

    rows = []
    try:
        build_proposer("florence-sam2")
    except ProposerError as exc:
        rows.append(Row("accuracy", "florence-sam2 (every scene)", float("nan"), "",
                        note=f"not available here: {str(exc)[:90]}"))
    else:  # pragma: no cover - only on a machine with the weights
        rows.append(Row("accuracy", "florence-sam2 (every scene)", float("nan"), "",
                        note="weights load here; run this bench with a GPU to measure it"))
    rows.append(Row("accuracy", "yolo (every scene)", float("nan"), "",
                    note="not available here: needs --weights from a training run on labelled exports"))
    return rows


def run() -> list[Row]:
    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in SCENES:
            rows += _scene_rows(Path(tmp), scene)
    return rows + _unavailable()
