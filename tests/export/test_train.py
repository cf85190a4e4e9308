"""A 1-epoch yolo11n-seg training on a small export runs on the CPU, fully offline."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from labeltool.export import ExportFilters, ExportOptions, export_dataset

FONT = Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")
SCRIPT = Path(__file__).with_name("offline_train.py")


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_one_epoch_of_yolo11n_seg_trains_offline_on_the_export(labelled_store, tmp_path, monkeypatch):
    assert FONT.is_file(), "install fonts-dejavu-core (make sysdeps) for the ultralytics font"
    result = export_dataset(
        labelled_store, tmp_path / "ds", fmt="yolo",
        filters=ExportFilters(videos=("Suturing_B001", "Suturing_D001")), options=ExportOptions(progress=False),
    )
    # ultralytics looks for Arial.ttf in its config dir and downloads it when missing
    config = tmp_path / "yolo-config"
    (config / "Ultralytics").mkdir(parents=True)
    shutil.copy(FONT, config / "Ultralytics" / "Arial.ttf")
    env = {**os.environ, "YOLO_OFFLINE": "1", "YOLO_CONFIG_DIR": str(config), "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), str(result.out / "data.yaml"), str(tmp_path / "runs"), "160"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=280,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["attempts"] == [], f"ultralytics tried the network: {report['attempts']}"
    assert report["weights"] == ["best.pt", "last.pt"]
    for split in ("train", "val"):
        scan = report["scans"][split]
        expected = result.manifest["counts"]["per_split"][split]
        assert scan["corrupt"] == 0 and scan["missing"] == 0 and scan["messages"] == []
        assert scan["found"] == scan["total"] == expected["images"]
        assert scan["empty"] == expected["background_images"]
    assert "Downloading" not in proc.stderr and "font" not in proc.stderr.lower()

    # The supervised stage feeds back: the trained weights run as the ``yolo`` proposer.
    from sqlalchemy import func, select

    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer
    from labeltool.store.models import Proposal, Run

    monkeypatch.setenv("YOLO_CONFIG_DIR", str(config))
    monkeypatch.setenv("YOLO_OFFLINE", "1")
    best = sorted((tmp_path / "runs").rglob("best.pt"))
    assert len(best) == 1, best
    proposer = build_proposer("yolo", weights=str(best[0]), device="cpu", conf=0.001)
    summary = run_proposer(labelled_store, proposer, videos=["Suturing_C001"], max_frames=2)
    assert summary.frames_done == 2
    run = labelled_store.read(lambda s: s.scalars(select(Run).where(Run.proposer == "yolo")).one())
    assert run.model_ids["yolo"]["id"] == str(best[0])
    n = labelled_store.read(lambda s: s.scalar(select(func.count()).select_from(Proposal).where(Proposal.run_id == run.id)))
    assert n == 4  # 2 frames x 2 tools
