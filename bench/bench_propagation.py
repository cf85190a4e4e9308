"""Propagation confidence against the truth, on synthetic trials of a seed never used in development.

For each trial (``jigsaws`` scene, seed :data:`SEED`, 15 fps as stored) and tool, the
ground-truth mask of a start frame is propagated by DIS flow
(:func:`labeltool.refine.propagate.track_flow`, no early stop) over the next :data:`SPAN`
stored frames, every :data:`STEP` frames. Each propagated frame has a confidence and a true IoU
with the ground truth. Reported: the Spearman rank correlation of the two; the mean IoU of frames
the default threshold (0.7) would keep against those it would stop at; and how many of the frames
whose mask has drifted (true IoU < 0.5) the threshold catches. Speed: milliseconds per propagated
frame (two DIS flows and the checks), against one DIS flow alone (the old propagation's cost).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.common import Row

SEED, TRIALS, SECONDS = 41, 3, 6.0
SPAN, STEP = 8, 6


def _frames(root: Path, name: str) -> list:
    import cv2

    cap = cv2.VideoCapture(str(root / "Suturing" / "video" / f"{name}_capture1.avi"))
    out = []
    ok, frame = cap.read()
    while ok:
        out.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        ok, frame = cap.read()
    cap.release()
    return out


def run() -> list[Row]:
    import cv2
    import numpy as np

    from labeltool.masks import mask_iou
    from labeltool.refine.propagate import MIN_CONFIDENCE, track_flow
    from labeltool.synth import generate_dataset, load_ground_truth

    conf, iou, per_frame = [], [], []
    with tempfile.TemporaryDirectory(prefix="bench-prop-") as tmp:
        root = Path(tmp)
        names = generate_dataset(root, n_videos=TRIALS, seed=SEED, duration_s=SECONDS, workers=1)
        for name in names:
            gt = load_ground_truth(root, name)
            native = _frames(root, name)
            stored = list(range(0, len(native), 2))  # 30 fps -> 15 fps, as ingest stores them
            for start in range(0, len(stored) - SPAN - 1, STEP):
                idx = stored[start:start + SPAN + 1]
                rgbs = [native[i] for i in idx]
                for tool in (0, 1):
                    seed_mask = gt.mask(idx[0], tool)
                    if seed_mask.sum() < 200:
                        continue
                    t0 = time.perf_counter()
                    track = track_flow(rgbs, seed_mask, None, min_confidence=None)
                    per_frame.append((time.perf_counter() - t0) / max(1, len(track.steps)))
                    for k, step in enumerate(track.steps, start=1):
                        conf.append(step.confidence)
                        iou.append(mask_iou(step.mask, gt.mask(idx[k], tool)))
        dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
        g0, g1 = (cv2.cvtColor(native[i], cv2.COLOR_RGB2GRAY) for i in (0, 2))
        one = []
        for _ in range(10):
            t0 = time.perf_counter()
            dis.calc(g1, g0, None)
            one.append(time.perf_counter() - t0)
    conf, iou = np.array(conf), np.array(iou)
    kept, stopped = iou[conf >= MIN_CONFIDENCE], iou[conf < MIN_CONFIDENCE]
    drifted = iou < 0.5
    rank = lambda v: np.argsort(np.argsort(v, kind="stable"), kind="stable")  # noqa: E731  (ties by order)
    rho = float(np.corrcoef(rank(conf), rank(iou))[0, 1])
    note = f"seed {SEED}, {TRIALS} trials, {len(conf)} propagated frames"
    return [
        Row("propagation", "confidence vs true IoU, Spearman rho", rho, "", note=note),
        Row("propagation", "mean true IoU, frames kept (confidence >= 0.7)", float(kept.mean()) if kept.size else float("nan"),
            "", baseline=float(stopped.mean()) if stopped.size else None,
            baseline_name="frames the threshold stops at", note=f"{kept.size} kept, {stopped.size} stopped"),
        Row("propagation", "drifted frames (true IoU < 0.5) caught by the threshold",
            100.0 * float((conf[drifted] < MIN_CONFIDENCE).mean()) if drifted.any() else float("nan"), "%",
            note=f"{int(drifted.sum())} drifted frames"),
        Row("propagation", "good frames (true IoU >= 0.8) stopped by the threshold",
            100.0 * float((conf[iou >= 0.8] < MIN_CONFIDENCE).mean()) if (iou >= 0.8).any() else float("nan"), "%",
            note="false alarms"),
        Row("propagation", "time per propagated frame (flow + confidence)", 1000.0 * float(np.median(per_frame)), "ms",
            baseline=1000.0 * float(np.median(one)), baseline_name="one DIS flow"),
    ]


if __name__ == "__main__":
    from bench.common import format_table

    print(format_table(run()))
