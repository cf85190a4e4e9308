"""`labeltool train --kind learned` into a real store: the model row, proposing with it, provenance."""

from __future__ import annotations

import json

from click.testing import CliRunner
from sqlalchemy import select

from labeltool.cli import cli
from labeltool.learn import TrainOptions, train_model
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import run_proposer
from labeltool.record import LabelStatus
from labeltool.store.labels import get_label, save_label
from labeltool.store.models import Frame, Label, Proposal, Run, Video
from labeltool.store.models_registry import list_models, model_weights
from labeltool.store.users import add_user
from tests.learn.conftest import QUICK_STEPS


def _cli(store, *args):
    result = CliRunner().invoke(cli, ["--db", store.url, *args], catch_exceptions=False)
    return result


def test_training_registers_a_model_with_its_provenance(trained_store):
    [m] = trained_store.read(list_models)
    assert (m.name, m.kind, m.size_wh) == ("quick", "learned", (640, 480))
    snap = m.train_labels
    assert snap["videos"] == ["Suturing_B001"] and snap["frames"] == 24 and snap["labels"] == 48
    assert snap["held_out_frames"] == 6 and snap["unseen_frames"] == 30 and snap["unseen_videos"] == ["Suturing_C001"]
    assert len(snap["labels_sha256"]) == 64 and snap["max_revision_id"] > 0
    assert m.params["steps"] == QUICK_STEPS and m.params["train_steps_done"] == QUICK_STEPS
    assert m.train_seconds > 0 and m.code_version.startswith("0.1.0") and m.created_by
    for group, frames in (("seen", 6), ("unseen", 30)):
        v = m.validation[group]
        assert v["frames"] == frames and 0.0 <= v["iou_median"] <= 1.0 and v["n_iou"] > 0 and v["n_tip"] > 0
    blob = trained_store.read(lambda s: model_weights(s, m.id))
    assert len(blob) == m.weights_bytes and m.revision.startswith("sha256:")


def test_the_label_snapshot_hash_follows_the_label_versions(curated_store):
    a = train_model(curated_store, TrainOptions(videos=("Suturing_B001",), steps=1, threads=1)).model
    b = train_model(curated_store, TrainOptions(videos=("Suturing_B001",), steps=1, threads=1)).model
    assert a.train_labels["labels_sha256"] == b.train_labels["labels_sha256"] and (a.name, b.name) == ("learned-1", "learned-2")

    def edit(session):  # 7 frames: more than the 6 held out, so at least one trained-on label changes
        for index in range(7):
            frame = session.scalar(select(Frame).join(Video).where(Video.name == "Suturing_B001", Frame.index == index))
            rec = get_label(session, frame.id, "left")
            moved = rec.with_changes(tip_xy=None) if rec.tip_xy is not None else rec
            save_label(session, moved, frame_id=frame.id, expected_version=rec.version, user_id=None, action="edit")

    curated_store.write(edit)
    c = train_model(curated_store, TrainOptions(videos=("Suturing_B001",), steps=1, threads=1)).model
    assert c.train_labels["labels_sha256"] != a.train_labels["labels_sha256"]
    assert c.train_labels["frames"] == a.train_labels["frames"]


def test_proposing_with_the_model_records_it_and_keeps_human_edits(trained_store):
    [m] = trained_store.read(list_models)

    def human_edit(session):
        user = add_user(session, "ana", "resident", "resident-pass-1")
        frame = session.scalar(select(Frame).join(Video).where(Video.name == "Suturing_D001", Frame.index == 3))
        empty = get_label(session, frame.id, "left")
        assert empty is None
        from labeltool.record import LabelRecord

        rec = LabelRecord.absent(tool="left", size_hw=(480, 640), status=LabelStatus.ABSENT)
        save_label(session, rec, frame_id=frame.id, expected_version=0, user_id=user.id, action="absent")
        return frame.id

    fid = trained_store.write(human_edit)
    proposer = build_proposer("learned", model="quick", store=trained_store)
    summary = run_proposer(trained_store, proposer, videos=["Suturing_D001"])
    assert summary.frames_done == 30 and summary.outcomes["kept-human"] == 1
    run = trained_store.read(lambda s: s.scalars(select(Run).where(Run.proposer == "learned")).one())
    assert run.model_ids == {"learned": {"id": f"model:{m.id}", "name": "quick", "revision": m.revision}}
    assert run.params["model_id"] == m.id and run.status == "finished"
    props = trained_store.read(lambda s: list(s.scalars(select(Proposal).where(Proposal.run_id == run.id))))
    assert len(props) == 60 and all(p.payload["flags"]["model_id"] == m.id for p in props)
    assert all(p.payload["source"] == "learned" and 0.0 <= p.score <= 1.0 for p in props)
    kept = trained_store.read(lambda s: get_label(s, fid, "left"))
    assert kept.status is LabelStatus.ABSENT and kept.source == "human"
    # Resumable: the same model again continues the finished run and proposes nothing new.
    again = run_proposer(trained_store, build_proposer("learned", model=str(m.id), store=trained_store),
                         videos=["Suturing_D001"])
    assert again.resumed and again.frames_done == 0 and again.frames_skipped == 30
    assert trained_store.read(lambda s: len(list(s.scalars(select(Label).where(Label.source == "learned"))))) == 59


def test_train_models_and_propose_commands(curated_store):
    r = _cli(curated_store, "train", "--kind", "learned", "--videos", "Suturing_B001", "--steps", "2",
             "--threads", "1", "--name", "cli-model")
    assert r.exit_code == 0, r.output
    assert "registered model 1 'cli-model' (learned)" in r.output and "median IoU" in r.output
    r = _cli(curated_store, "models", "list")
    assert r.exit_code == 0 and "cli-model" in r.output and "learned" in r.output, r.output
    shown = json.loads(_cli(curated_store, "models", "show", "cli-model").output)
    assert shown["id"] == 1 and shown["train_labels"]["videos"] == ["Suturing_B001"]
    assert json.loads(_cli(curated_store, "models", "list", "--json").output)[0]["name"] == "cli-model"
    r = _cli(curated_store, "propose", "--proposer", "learned", "--model", "1", "--video", "Suturing_D001",
             "--max-frames", "2")
    assert r.exit_code == 0 and "run 1 (learned) started: 2 frames proposed" in r.output, r.output
    r = _cli(curated_store, "models", "remove", "cli-model")
    assert r.exit_code == 0 and "removed model 1 'cli-model'" in r.output
    assert curated_store.read(list_models) == []
    run = curated_store.read(lambda s: s.scalars(select(Run)).one())
    assert run.model_ids["learned"]["name"] == "cli-model"  # the run keeps what it used
