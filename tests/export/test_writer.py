"""All-or-nothing writes, --overwrite, the export root and the fidelity gate."""

from __future__ import annotations

import os

import pytest
from sqlalchemy import delete, select

from labeltool.export import ExportError, ExportOptions, export_dataset
from labeltool.export.manifest import load_manifest
from labeltool.export.writer import ROOT_ENV, check_out_path
from labeltool.store import StoreError
from labeltool.store.models import Frame, FrameImage, Video
from tests.export.builders import SPECIAL, SPECIAL_VIDEO, n_parts, stored_labels

QUIET = ExportOptions(progress=False)


def _leftovers(parent):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def _drop_image(store, name: str, index: int) -> None:
    def write(session):
        video = session.scalar(select(Video).where(Video.name == name))
        frame = session.scalar(select(Frame).where(Frame.video_id == video.id, Frame.index == index))
        session.execute(delete(FrameImage).where(FrameImage.frame_id == frame.id))

    store.write(write)


def test_non_empty_out_is_refused_and_left_alone(labelled_store, out_root):
    out = out_root / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(ExportError, match="is not empty; pass --overwrite"):
        export_dataset(labelled_store, out, fmt="yolo", options=QUIET)
    with pytest.raises(ExportError, match="is not a labeltool export .* refusing to replace it even with --overwrite"):
        export_dataset(labelled_store, out, fmt="yolo", options=ExportOptions(progress=False, overwrite=True))
    assert (out / "notes.txt").read_text() == "keep me" and len(list(out.iterdir())) == 1
    (out_root / "file").write_text("x")
    with pytest.raises(ExportError, match="is a file"):
        export_dataset(labelled_store, out_root / "file", fmt="yolo", options=QUIET)


def test_empty_out_is_used_and_overwrite_replaces_a_previous_export(labelled_store, out_root):
    out = out_root / "ds"
    out.mkdir()
    first = export_dataset(labelled_store, out, fmt="coco", options=QUIET)
    assert load_manifest(out)["format"] == "coco" and first.out == out.resolve()
    second = export_dataset(labelled_store, out, fmt="yolo", options=ExportOptions(progress=False, overwrite=True))
    assert load_manifest(out)["format"] == "yolo" and second.out == out.resolve()
    assert not (out / "annotations").exists() and (out / "data.yaml").is_file()
    assert _leftovers(out_root) == []


def test_a_failure_while_writing_leaves_nothing_behind(labelled_store, out_root):
    previous = export_dataset(labelled_store, out_root / "old", fmt="yolo", options=QUIET)
    _drop_image(labelled_store, "Suturing_D001", 12)
    with pytest.raises(StoreError, match="has no stored image"):
        export_dataset(labelled_store, out_root / "new", fmt="yolo", options=QUIET)
    assert not (out_root / "new").exists()
    with pytest.raises(StoreError, match="has no stored image"):
        export_dataset(labelled_store, out_root / "old", fmt="yolo", options=ExportOptions(progress=False, overwrite=True))
    assert load_manifest(out_root / "old") == previous.manifest  # the old export is untouched
    assert _leftovers(out_root) == []


def test_export_root_confines_out(labelled_store, out_root, tmp_path, monkeypatch):
    monkeypatch.setenv(ROOT_ENV, str(out_root))
    inside = export_dataset(labelled_store, out_root / "a" / "b", fmt="coco", options=QUIET)
    assert inside.out == (out_root / "a" / "b").resolve()
    outside = tmp_path / "elsewhere"
    (out_root / "link").symlink_to(tmp_path, target_is_directory=True)
    cases = [
        (tmp_path / "elsewhere", "outside the export root"),
        (out_root / "a" / ".." / "c", "contains '..'"),
        (out_root / "link" / "escape", "outside the export root"),  # a symlink out of the root
        (out_root, "outside the export root"),  # the root itself
    ]
    for out, message in cases:
        with pytest.raises(ExportError, match=message):
            export_dataset(labelled_store, out, fmt="coco", options=QUIET)
    assert not outside.exists() and not (tmp_path / "escape").exists()
    monkeypatch.setenv(ROOT_ENV, str(tmp_path / "missing"))
    with pytest.raises(ExportError, match="is not a folder"):
        check_out_path(out_root / "x")
    monkeypatch.delenv(ROOT_ENV)
    os.symlink(out_root / "a", out_root / "alias")
    with pytest.raises(ExportError, match="symbolic link"):
        check_out_path(out_root / "alias", overwrite=True)


def test_fidelity_gate_fails_with_the_worst_instances_unless_forced(labelled_store, out_root):
    index, tool = SPECIAL["parts"]
    strict = ExportOptions(progress=False, min_iou=1.0)
    expected = (r"^(\d+) instance\(s\) read back below IoU 1 \(train/Suturing_\w+_\d{6} "
                r"(left|right) IoU 0\.9\d\d[,)].*--force to export anyway \(nothing was written\)")
    with pytest.raises(ExportError, match=expected) as err:
        export_dataset(labelled_store, out_root / "strict", fmt="yolo", options=strict)
    assert not (out_root / "strict").exists()
    forced = export_dataset(labelled_store, out_root / "forced", fmt="yolo",
                            options=ExportOptions(progress=False, min_iou=1.0, force=True))
    below = forced.manifest["fidelity"]["below_threshold"]
    assert len(below) == int(err.value.args[0].split()[0])
    assert {"file": f"train/{SPECIAL_VIDEO}_{index:06d}", "tool": tool} in [
        {"file": b["file"], "tool": b["tool"]} for b in below
    ]
    assert [b["iou"] for b in below] == sorted(b["iou"] for b in below) and below[0]["iou"] > 0.98
    for b in below:  # only masks with separate parts lose pixels (the bridges)
        labels, _ = stored_labels(labelled_store, b["file"].split("/")[1])
        assert n_parts(labels[b["tool"]].mask) >= 2, b
    assert any("--force" in w for w in forced.warnings)
    coco = export_dataset(labelled_store, out_root / "coco", fmt="coco", options=strict)  # COCO is exact
    assert coco.fidelity.min_iou == 1.0
