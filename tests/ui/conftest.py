"""UI fixtures: a store with users, assignments, sampler picks and ground-truth-made proposals.

Proposals come from the synthetic ground truth (shifted and dilated masks, jittered tips) via
``apply_proposal`` with a Run of proposer ``test-fixture``, so these tests do not depend on
any real proposer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from labeltool.record import TOOLS, LabelRecord
from labeltool.store import Store
from tests.db import copy_db

PASSWORD = "correct-horse-9"
USERS = {  # name -> role
    "rita": "resident",
    "remy": "resident",
    "eve": "engineer",
    "leo": "lead",
}
SHIFT_PX = 5
DILATE_PX = 3
MISSED = {("Suturing_B001", 9, "right"), ("Suturing_B001", 19, "right")}  # the proposer lost these tools


def _bad_mask(mask: np.ndarray) -> np.ndarray:
    """A plausible but imperfect proposal: dilated and shifted right (no wrap-around)."""
    import cv2

    k = 2 * DILATE_PX + 1
    out = cv2.dilate(mask.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    shifted = np.zeros_like(out)
    shifted[:, SHIFT_PX:] = out[:, :-SHIFT_PX]
    return shifted


def populate(store: Store, synth_dir: Path) -> dict:
    """Users, assignments, one sampled video, frame selections and proposals for every frame."""
    from sqlalchemy import select

    from labeltool.masks import mask_iou
    from labeltool.store.labels import apply_proposal
    from labeltool.store.models import Assignment, Frame, FrameSelection, Run, SamplingDecision, Video
    from labeltool.store.users import add_user
    from labeltool.synth import load_ground_truth

    rng = np.random.default_rng(5)
    info: dict = {"users": {}, "videos": {}}

    def _tx(session) -> None:
        for name, role in USERS.items():
            info["users"][name] = add_user(session, name, role, PASSWORD).id
        videos = list(session.scalars(select(Video).order_by(Video.name)))
        for v in videos:
            info["videos"][v.name] = v.id
        b, c, d = (v.id for v in videos[:3])
        session.add_all([
            Assignment(video_id=b, user_id=info["users"]["rita"], lane=0),
            Assignment(video_id=c, user_id=info["users"]["rita"], lane=0),
            Assignment(video_id=d, user_id=info["users"]["remy"], lane=0),
            Assignment(video_id=b, user_id=info["users"]["remy"], lane=1),  # second annotator
        ])
        session.add(SamplingDecision(batch="b1", video_id=c, picked=True, split="train", stratum="I", seed=0, reason={}))
        session.add(SamplingDecision(batch="b1", video_id=b, picked=False, split=None, stratum="N", seed=0, reason={}))
        run = Run(proposer="test-fixture", code_version="test", status="finished", params={})
        session.add(run)
        session.flush()
        for v in videos:
            gt = load_ground_truth(synth_dir, v.name)
            frames = list(session.scalars(select(Frame).where(Frame.video_id == v.id).order_by(Frame.index)))
            prev: dict[str, np.ndarray] = {}
            for fr in frames:
                for ti, tool in enumerate(TOOLS):
                    m = gt.mask(fr.source_index, ti)
                    if not m.any() or (v.name, fr.index, tool) in MISSED:
                        continue
                    bad = _bad_mask(m)
                    tip = None
                    if gt.visible[fr.source_index, ti]:
                        tx, ty = gt.tip_xy[fr.source_index, ti] + rng.normal(0, 1.5, 2)
                        tip = (float(np.clip(tx, 0, v.width - 1)), float(np.clip(ty, 0, v.height - 1)))
                    flags = {"iou_prev": round(mask_iou(prev[tool], bad), 4)} if tool in prev else {}
                    rec = LabelRecord.from_mask(bad, tool=tool, tip_xy=tip, score=float(rng.uniform(0.5, 0.95)),
                                                source="test-fixture", flags=flags)
                    apply_proposal(session, rec, frame_id=fr.id, run_id=run.id)
                    prev[tool] = bad
            if v.id == c:
                for fr in frames[::7]:
                    session.add(FrameSelection(batch="b1", frame_id=fr.id, reason="spread", difficulty=None))
        info["run_id"] = run.id

    store.write(_tx)
    return info


@pytest.fixture(scope="session")
def ui_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    """The ingested store plus :func:`populate` (built once; tests copy it)."""
    path = copy_db(ingested_db, tmp_path_factory.mktemp("ui") / "ui.db")
    s = Store.open(f"sqlite:///{path}")
    populate(s, synth_dir)
    s.close()
    return path


@pytest.fixture
def ui_store(ui_db: Path, tmp_path: Path):
    """A private writable copy of the populated UI store."""
    dst = copy_db(ui_db, tmp_path / "ui.db")
    s = Store.open(f"sqlite:///{dst}")
    yield s
    s.close()


@pytest.fixture
def users(ui_store: Store) -> dict:
    """``name -> SessionUser`` for the fixture users."""
    from sqlalchemy import select

    from labeltool.store.models import User
    from labeltool.curate.users import SessionUser

    rows = ui_store.read(lambda s: list(s.scalars(select(User))))
    return {u.name: SessionUser(id=u.id, name=u.name, role=u.role) for u in rows}


@pytest.fixture
def videos(ui_store: Store) -> dict:
    """``video name -> id``."""
    from labeltool.store.videos import list_videos

    return {v.name: v.id for v in ui_store.read(list_videos)}


@pytest.fixture(scope="session")
def tiny_sam2_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A randomly initialised, very small SAM 2 image model saved with save_pretrained."""
    from transformers import Sam2Config, Sam2ImageProcessor, Sam2Model, Sam2Processor
    from transformers.models.sam2.configuration_sam2 import (
        Sam2HieraDetConfig, Sam2MaskDecoderConfig, Sam2PromptEncoderConfig, Sam2VisionConfig,
    )

    hiera = Sam2HieraDetConfig(
        hidden_size=16, embed_dim_per_stage=[16, 32, 64, 128], num_attention_heads_per_stage=[1, 1, 1, 1],
        blocks_per_stage=[1, 1, 2, 1], global_attention_blocks=[3], window_size_per_stage=[8, 4, 7, 7],
        image_size=[256, 256],
    )
    vision = Sam2VisionConfig(backbone_config=hiera, backbone_channel_list=[128, 64, 32, 16], fpn_hidden_size=32,
                              backbone_feature_sizes=[[64, 64], [32, 32], [16, 16]])
    config = Sam2Config(vision_config=vision, prompt_encoder_config=Sam2PromptEncoderConfig(hidden_size=32, image_size=256),
                        mask_decoder_config=Sam2MaskDecoderConfig(hidden_size=32))
    out = tmp_path_factory.mktemp("tiny-sam2")
    Sam2Model(config).eval().save_pretrained(out)
    Sam2Processor(image_processor=Sam2ImageProcessor(size={"height": 256, "width": 256})).save_pretrained(out)
    return out
