"""The learned proposer, trained on a few corrected frames, beats `classical` where classical is weak.

The scene: the ``jigsaws`` preset (black shafts on a dark bench around a white pad, clutter,
compression), two 2-second videos of seed 2031 (not looked at while the learned proposer
was developed). classical's hand-written appearance rules do not transfer to it; the
learned proposer, trained for :data:`STEPS` steps on one torch thread on five corrected
frames of the first video, must beat it by a wide margin on that video's other frames and
beat it on the second video, which it never saw (one video and 200 steps are too little to
generalise well; ``python -m bench learn`` measures the full learning curve). Kept small so
that it runs in about 85 CPU seconds (one core).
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

CURATED_PER_VIDEO = 5
STEPS = 200
TRAIN_VIDEO, UNSEEN_VIDEO = "Suturing_B001", "Suturing_C001"


def _curate(store: Store, synth_dir) -> set[int]:
    """Ground truth on five frames of the training video, as a resident's accepted labels;
    returns their source frame indices."""
    curated: set[int] = set()

    def write(session) -> None:
        for name in (TRAIN_VIDEO,):
            gt = load_ground_truth(synth_dir, name)
            frames = list(session.scalars(select(Frame).join(Video).where(Video.name == name).order_by(Frame.index)))
            for j in np.linspace(0, len(frames) - 1, CURATED_PER_VIDEO).round().astype(int):
                curated.add(frames[j].source_index)
                for k in range(2):
                    rec = gt.label_record(frames[j].source_index, k)
                    current = get_label(session, frames[j].id, rec.tool)
                    save_label(session, rec, frame_id=frames[j].id, expected_version=current.version if current else 0,
                               user_id=None, action="accept" if rec.status is LabelStatus.ACCEPTED else "absent")

    store.write(write)
    return curated


def _median_iou(store: Store, synth_dir, run_id: int, video: str, skip: set[int]) -> float:
    from labeltool.record import LabelRecord
    from labeltool.store.models import Proposal

    gt = load_ground_truth(synth_dir, video)
    rows = store.read(lambda s: list(s.execute(
        select(Frame.source_index, Proposal.payload).join(Frame, Frame.id == Proposal.frame_id)
        .join(Video, Video.id == Frame.video_id).where(Proposal.run_id == run_id, Video.name == video))))
    ious = []
    for src, payload in rows:
        if src in skip:
            continue
        rec = LabelRecord.from_payload(payload)
        truth = gt.mask(src, 0 if rec.tool == "left" else 1)
        if truth.sum() >= 50:
            ious.append(mask_iou(rec.mask, truth))
    assert len(ious) > 35
    return float(np.median(ious))


SEED = 2031


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_learned_beats_classical_on_the_jigsaws_scene(tmp_path):
    from labeltool.ingest import ingest_path
    from labeltool.synth import generate_dataset

    synth_dir = tmp_path / "data"
    generate_dataset(synth_dir, n_videos=2, seed=SEED, duration_s=2.0, scene="jigsaws")
    store = Store.open(f"sqlite:///{tmp_path / 'jigsaws.db'}")
    try:
        assert ingest_path(store, synth_dir).ok
        classical = run_proposer(store, build_proposer("classical"))
        curated = _curate(store, synth_dir)
        model = train_model(store, TrainOptions(kind="learned", videos=(TRAIN_VIDEO,), steps=STEPS, threads=1,
                                                val_fraction=0.0)).model
        learned = run_proposer(store, build_proposer("learned", model=model.name, store=store))
        got = {}
        for video in (TRAIN_VIDEO, UNSEEN_VIDEO):  # the other frames of the curated one, and never seen
            skip = curated if video == TRAIN_VIDEO else set()
            got[video] = (_median_iou(store, synth_dir, learned.run_id, video, skip),
                          _median_iou(store, synth_dir, classical.run_id, video, skip))
        print({v: f"learned {a:.3f}, classical {c:.3f}" for v, (a, c) in got.items()})
        a, c = got[TRAIN_VIDEO]
        assert a >= 0.8 and a > c + 0.2, got  # 0.92 against 0.00 when written
        a, c = got[UNSEEN_VIDEO]
        assert a > c + 0.05, got  # 0.51 against 0.40 when written
    finally:
        store.close()
