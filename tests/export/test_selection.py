"""Which labels an export holds: statuses, pseudo-labels, undecided tools, splits, clear errors."""

from __future__ import annotations

import json

import pytest
from sqlalchemy import select

from labeltool.export import ExportError, ExportFilters, ExportOptions, export_dataset
from labeltool.record import TOOLS, LabelStatus
from labeltool.store.labels import apply_proposal, get_label, save_label
from labeltool.store.models import Frame, Run, Video
from labeltool.store.users import add_user
from tests.export.builders import gt_record

QUIET = ExportOptions(progress=False)
VIDEO = "Suturing_C001"


def _frames(session, name: str) -> list[Frame]:
    video = session.scalar(select(Video).where(Video.name == name))
    return list(session.scalars(select(Frame).where(Frame.video_id == video.id).order_by(Frame.index)))


def _propose(store, synth_dir, name: str, n_frames: int, *, split: str | None = "train") -> None:
    """A proposer run over the first frames of one video (ground truth with a score)."""
    from labeltool.synth import load_ground_truth

    gt = load_ground_truth(synth_dir, name)

    def write(session):
        run = Run(proposer="synthetic", code_version="test", model_ids={}, params={})
        session.add(run)
        session.flush()
        for frame in _frames(session, name)[:n_frames]:
            for k in range(len(TOOLS)):
                record = gt_record(gt, frame.source_index, k, status=LabelStatus.PROPOSED)
                record = record.with_changes(status=LabelStatus.PROPOSED, score=0.75, source="synthetic")
                apply_proposal(session, record, frame_id=frame.id, run_id=run.id)
        session.scalar(select(Video).where(Video.name == name)).split = split

    store.write(write)


def _accept(store, synth_dir, name: str, n_frames: int, *, tools=TOOLS, split: str | None = "train") -> None:
    from labeltool.synth import load_ground_truth

    gt = load_ground_truth(synth_dir, name)

    def write(session):
        user = add_user(session, "ana", "resident", "ana-password")
        for frame in _frames(session, name)[:n_frames]:
            for tool in tools:
                record = gt_record(gt, frame.source_index, TOOLS.index(tool))
                current = get_label(session, frame.id, tool)
                save_label(session, record, frame_id=frame.id, expected_version=current.version if current else 0,
                           user_id=user.id, action="accept")
        session.scalar(select(Video).where(Video.name == name)).split = split

    store.write(write)


def test_store_without_accepted_labels_says_how_to_get_some(ingested_store, synth_dir, out_root):
    with pytest.raises(ExportError, match="no accepted labels.*accept labels in the editor first, or pass --include-proposed"):
        export_dataset(ingested_store, out_root / "x", fmt="yolo", options=QUIET)
    _propose(ingested_store, synth_dir, VIDEO, 4)
    with pytest.raises(ExportError, match=r"labels in the store: proposed 8\)"):
        export_dataset(ingested_store, out_root / "x", fmt="coco", options=QUIET)
    assert list(out_root.iterdir()) == []  # nothing half-written


def test_include_proposed_exports_pseudo_labels_tagged_with_source_and_score(ingested_store, synth_dir, out_root):
    _propose(ingested_store, synth_dir, VIDEO, 5)
    _accept(ingested_store, synth_dir, VIDEO, 2)  # frames 0-1 accepted, 2-4 still proposed
    accepted_only = export_dataset(ingested_store, out_root / "a", fmt="coco", options=QUIET)
    assert accepted_only.manifest["counts"]["images"] == 2
    result = export_dataset(ingested_store, out_root / "p", fmt="coco",
                            filters=ExportFilters(include_proposed=True), options=QUIET)
    coco = json.loads((result.out / "annotations" / "instances_train.json").read_text())
    assert len(coco["images"]) == 5
    tags = {(a["status"], a["source"], a["score"]) for a in coco["annotations"]}
    assert ("proposed", "synthetic", 0.75) in tags and ("accepted", "human", None) in tags
    counts = result.manifest["counts"]
    assert counts["proposed_instances"] > 0 and counts["per_source"]["synthetic"] == counts["proposed_instances"]
    assert result.manifest["filters"]["statuses"] == ["accepted", "proposed"]


def test_frames_with_an_undecided_tool_are_skipped_unless_partial_is_allowed(ingested_store, synth_dir, out_root):
    _accept(ingested_store, synth_dir, VIDEO, 3, tools=("left",))
    with pytest.raises(ExportError, match="none has both tools decided.*--allow-partial"):
        export_dataset(ingested_store, out_root / "x", fmt="yolo", options=QUIET)
    result = export_dataset(ingested_store, out_root / "partial", fmt="yolo",
                            filters=ExportFilters(allow_partial=True), options=QUIET)
    assert result.manifest["counts"]["images"] == 3
    assert result.manifest["counts"]["per_split"]["train"]["per_class"] == {"left_tool": 3}


def test_a_frame_with_a_rejected_tool_is_done_but_not_exported(labelled_store, out_root):
    def reject(session):
        frame = _frames(session, VIDEO)[0]
        current = get_label(session, frame.id, "right")
        save_label(session, current.with_changes(status=LabelStatus.REJECTED), frame_id=frame.id,
                   expected_version=current.version, user_id=None, action="reject")

    labelled_store.write(reject)
    result = export_dataset(labelled_store, out_root / "r", fmt="yolo", options=QUIET)
    assert result.manifest["counts"]["images"] == 89
    assert result.manifest["counts"]["skipped"] == {"frames with a rejected tool": 1}
    assert result.manifest["counts"]["labels_not_exported"] == {"accepted": 1, "rejected": 1}
    assert not (result.out / "labels" / "train" / f"{VIDEO}_000000.txt").exists()


def test_videos_without_split_need_the_sampler_or_split_all(ingested_store, synth_dir, out_root):
    _accept(ingested_store, synth_dir, VIDEO, 2, split=None)
    with pytest.raises(ExportError, match=r"Suturing_C001 have no train/val split; run `labeltool sample`.*--split-all"):
        export_dataset(ingested_store, out_root / "x", fmt="yolo", options=QUIET)
    result = export_dataset(ingested_store, out_root / "all", fmt="yolo",
                            filters=ExportFilters(split_all="val"), options=QUIET)
    assert result.manifest["counts"]["per_split"].keys() == {"val"}
    text = (result.out / "data.yaml").read_text()
    assert "train: images/val" in text and "val: images/val" in text


@pytest.mark.parametrize("filters,message", [
    # unknown video names are named back
    (dict(videos=("Suturing_Z999",)), "no video 'Suturing_Z999' in the store"),
    # rejected labels are never exported
    (dict(statuses=("rejected",)), "status rejected cannot be exported"),
    # a split that does not exist
    (dict(split_all="holdout"), "--split-all must be one of train, val, test"),
])
def test_bad_filters_name_the_fix(labelled_store, out_root, filters, message):
    with pytest.raises(ExportError, match=message):
        export_dataset(labelled_store, out_root / "x", fmt="yolo", filters=ExportFilters(**filters), options=QUIET)
    assert list(out_root.iterdir()) == []


def test_unknown_format_and_bad_threshold(labelled_store, out_root):
    with pytest.raises(ExportError, match="unknown export format 'voc'; choose one of yolo, yolo-pose, coco"):
        export_dataset(labelled_store, out_root / "x", fmt="voc", options=QUIET)
    with pytest.raises(ExportError, match=r"--min-iou must lie in \[0, 1\]"):
        ExportOptions(min_iou=1.5)
