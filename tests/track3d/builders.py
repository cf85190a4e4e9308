"""Ground-truth labels and runs in a store, for the 3D evaluation tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sqlalchemy import select

from labeltool.record import TOOLS, LabelRecord, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import apply_proposal, save_label
from labeltool.store.models import Run, Video
from labeltool.synth import load_ground_truth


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

    def write(session) -> None:
        for fid, rec in items:
            save_label(session, rec, frame_id=fid, expected_version=0, user_id=None, action=status.value)

    store.write(write)
    return len(items)


def store_gt_run(store: Store, synth_dir: Path, *, proposer: str = "noisy-gt", **kw) -> int:
    """A proposer run whose proposals are the ground truth with tip noise; returns the run id."""
    items = list(gt_records(store, synth_dir, **kw))

    def write(session) -> int:
        run = Run(proposer=proposer, code_version="test", params={"tip_noise_px": kw.get("tip_noise_px", 0.0)},
                  status="finished")
        session.add(run)
        session.flush()
        for fid, rec in items:
            apply_proposal(session, rec.with_changes(source=proposer, score=0.9), frame_id=fid, run_id=run.id)
        run.frames_done = len({fid for fid, _ in items})
        return run.id

    return store.write(write)
