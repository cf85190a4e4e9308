"""The learned proposer, trained on a few corrected frames, beats `classical` where classical is weak.

The scene: the ``jigsaws`` preset (black shafts on a dark bench around a white pad, clutter,
compression), three 2-second videos of seed 2031 (not looked at while the learned proposer
was developed). classical's hand-written appearance rules do not transfer to it; the
learned proposer needs five corrected frames per video.
"""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import select

from labeltool.learn import TrainOptions, train_model
from labeltool.masks import mask_iou
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import run_proposer
from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.labels import get_label, save_label
from labeltool.store.models import Frame, Video
from labeltool.synth import load_ground_truth
from tests.export.builders import gt_record

CURATED_PER_VIDEO = 5
TRAIN_VIDEOS = ("Suturing_B001", "Suturing_C001")


def _curate(store: Store, synth_dir) -> None:
    def write(session) -> None:
        for name in TRAIN_VIDEOS:
            gt = load_ground_truth(synth_dir, name)
            frames = list(session.scalars(select(Frame).join(Video).where(Video.name == name).order_by(Frame.index)))
            for j in np.linspace(0, len(frames) - 1, CURATED_PER_VIDEO).round().astype(int):
                for k in range(2):
                    rec = gt_record(gt, frames[j].source_index, k)
                    current = get_label(session, frames[j].id, rec.tool)
                    save_label(session, rec, frame_id=frames[j].id, expected_version=current.version if current else 0,
                               user_id=None, action="accept" if rec.status is LabelStatus.ACCEPTED else "absent")

    store.write(write)


def _median_iou(store: Store, synth_dir, run_id: int, video: str) -> float:
    from labeltool.record import LabelRecord
    from labeltool.store.models import Proposal

    gt = load_ground_truth(synth_dir, video)
    rows = store.read(lambda s: list(s.execute(
        select(Frame.source_index, Proposal.payload).join(Frame, Frame.id == Proposal.frame_id)
        .join(Video, Video.id == Frame.video_id).where(Proposal.run_id == run_id, Video.name == video))))
    ious = []
    for src, payload in rows:
        rec = LabelRecord.from_payload(payload)
        truth = gt.mask(src, 0 if rec.tool == "left" else 1)
        if truth.sum() >= 50:
            ious.append(mask_iou(rec.mask, truth))
    assert len(ious) > 40
    return float(np.median(ious))


SEED = 2031


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_learned_beats_classical_on_the_jigsaws_scene(tmp_path):
    from labeltool.ingest import ingest_path
    from labeltool.synth import generate_dataset

    synth_dir = tmp_path / "data"
    generate_dataset(synth_dir, n_videos=3, seed=SEED, duration_s=2.0, scene="jigsaws")
    store = Store.open(f"sqlite:///{tmp_path / 'jigsaws.db'}")
    try:
        assert ingest_path(store, synth_dir).ok
        classical = run_proposer(store, build_proposer("classical"))
        _curate(store, synth_dir)
        model = train_model(store, TrainOptions(kind="learned", videos=TRAIN_VIDEOS, steps=300, threads=2)).model
        learned = run_proposer(store, build_proposer("learned", model=model.name, store=store))
        for video in ("Suturing_D001", "Suturing_B001"):  # unseen, and the other frames of a curated one
            c = _median_iou(store, synth_dir, classical.run_id, video)
            a = _median_iou(store, synth_dir, learned.run_id, video)
            print(f"{video}: learned {a:.3f}, classical {c:.3f}")
            assert a >= 0.75 and a > c + 0.2, (video, a, c)
    finally:
        store.close()
