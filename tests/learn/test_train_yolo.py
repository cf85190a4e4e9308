"""`labeltool train --kind yolo`: a 1-epoch yolo11n-seg on the curated labels, offline, registered, proposed with."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import select

from labeltool.store.models import Proposal, Run
from labeltool.store.models_registry import list_models

FONT = Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")
OFFLINE = Path(__file__).with_name("offline_cli.py")


def _offline(args: list[str], env: dict, cwd: Path) -> tuple[dict, subprocess.CompletedProcess]:
    proc = subprocess.run([sys.executable, str(OFFLINE), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=420)
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    return report, proc


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_yolo_trains_offline_registers_and_proposes(curated_store, tmp_path):
    assert FONT.is_file(), "install fonts-dejavu-core (make sysdeps) for the ultralytics font"
    # A fresh cache and ultralytics config folder: labeltool itself must provide the font offline.
    env = {**os.environ, "YOLO_OFFLINE": "1", "HF_HUB_OFFLINE": "1", "LABELTOOL_CACHE": str(tmp_path / "cache")}
    env.pop("YOLO_CONFIG_DIR", None)
    url = curated_store.url
    report, proc = _offline(["--db", url, "train", "--kind", "yolo", "--videos", "Suturing_B001",
                             "--epochs", "1", "--imgsz", "160", "--batch", "4", "--device", "cpu", "--name", "y1"],
                            env, tmp_path)
    assert report["exit"] == 0, proc.stderr[-4000:]
    assert report["attempts"] == [], f"ultralytics tried the network: {report['attempts']}"
    assert "Downloading" not in proc.stderr and "font" not in proc.stderr.lower()
    assert "registered model 1 'y1' (yolo)" in proc.stdout

    [model] = curated_store.read(list_models)
    assert model.kind == "yolo" and model.params["epochs"] == 1 and model.params["imgsz"] == 160
    assert model.train_labels["videos"] == ["Suturing_B001"]
    assert model.train_labels["unseen_videos"] == ["Suturing_C001"]
    scan = model.params["dataset_scan"]
    held = model.train_labels["held_out_frames"]
    assert scan["val"]["found"] == scan["val"]["total"] == held > 0
    assert scan["train"]["found"] == scan["train"]["total"] == model.train_labels["frames"]
    for split in ("train", "val"):
        assert scan[split]["corrupt"] == 0 and scan[split]["missing"] == 0 and scan[split]["messages"] == []
    assert model.validation["seen"]["frames"] == held and model.validation["unseen"]["frames"] == 30

    # The supervised stage feeds back: the registered weights run as the ``yolo`` proposer.
    report, proc = _offline(["--db", url, "propose", "--proposer", "yolo", "--model", "y1", "--video",
                             "Suturing_C001", "--max-frames", "2", "--device", "cpu"], env, tmp_path)
    assert report["exit"] == 0 and report["attempts"] == [], proc.stderr[-4000:]
    run = curated_store.read(lambda s: s.scalars(select(Run).where(Run.proposer == "yolo")).one())
    assert run.model_ids["yolo"] == {"id": f"model:{model.id}", "name": "y1", "revision": model.revision}
    assert run.params["model_id"] == model.id and run.params["imgsz"] == 160 and run.frames_done == 2
    props = curated_store.read(lambda s: list(s.scalars(select(Proposal).where(Proposal.run_id == run.id))))
    assert len(props) == 4  # 2 frames x 2 tools
    assert all(p.payload["flags"].get("model_id") == model.id for p in props if p.area > 0)
    assert list((tmp_path / "cache" / "models").glob("*.pt")), "the weights file the proposer read is cached"
