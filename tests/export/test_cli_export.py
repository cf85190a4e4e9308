"""``labeltool export yolo|yolo-pose|coco``: thin commands, one-line errors."""

from __future__ import annotations

import json

from click.testing import CliRunner
from sqlalchemy import func, select

from labeltool.cli import cli
from labeltool.store.models import Label


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_export_commands_write_and_report(labelled_store, out_root):
    db = labelled_store.url
    r = run("--db", db, "export", "yolo", out_root / "seg")
    assert r.exit_code == 0, r.output
    instances = labelled_store.read(
        lambda s: s.scalar(select(func.count()).select_from(Label).where(Label.status == "accepted", Label.area > 0))
    )
    assert f"exported 90 images, {instances} instances from 3 videos as yolo" in r.output
    assert "min IoU 0.9" in r.output and "median 1.0000" in r.output
    assert (out_root / "seg" / "data.yaml").is_file()
    r = run("--db", db, "export", "coco", out_root / "coco", "--video", "Suturing_D001,Suturing_C001",
            "--single-class", "--json")
    assert r.exit_code == 0, r.output
    manifest = json.loads(r.output)
    assert manifest["classes"] == ["tool"] and manifest["counts"]["images"] == 60
    assert manifest["filters"]["videos"] == ["Suturing_C001", "Suturing_D001"]
    r = run("--db", db, "export", "yolo-pose", out_root / "pose", "--no-images", "--status", "accepted",
            "--status", "corrected")
    assert r.exit_code == 0, r.output
    assert "fliplr=0" in r.output and not (out_root / "pose" / "images").exists()


def test_export_errors_are_one_line(labelled_store, ingested_store, out_root):
    r = run("--db", labelled_store.url, "export", "yolo", out_root / "a")
    assert r.exit_code == 0, r.output
    r = run("--db", labelled_store.url, "export", "yolo", out_root / "a")
    assert r.exit_code == 1 and r.output.startswith("Error: ") and "--overwrite" in r.output
    assert len(r.output.strip().splitlines()) == 1 and "Traceback" not in r.output
    r = run("--db", labelled_store.url, "export", "yolo", out_root / "a", "--overwrite")
    assert r.exit_code == 0, r.output
    r = run("--db", ingested_store.url, "export", "coco", out_root / "b")
    assert r.exit_code == 1 and "no accepted labels" in r.output and "--include-proposed" in r.output
    r = run("--db", labelled_store.url, "export", "coco", out_root / "c", "--status", "rejected")
    assert r.exit_code == 2 and "rejected" in r.output
    r = run("--db", labelled_store.url, "export", "yolo", out_root / "d", "--min-iou", "2")
    assert r.exit_code == 1 and "--min-iou must lie in [0, 1]" in r.output
    assert sorted(p.name for p in out_root.iterdir()) == ["a"]
