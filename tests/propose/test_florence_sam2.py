"""florence-sam2 end to end on a synthetic video into a real SQLite store, tiny models."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from sqlalchemy import func, select

from labeltool.cli import cli
from labeltool.propose.florence import FlorenceDetector
from labeltool.propose.hub import MissingWeightsError
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import run_proposer
from labeltool.store.models import Frame, Label, Proposal, Run, Video

from .conftest import TAUGHT_BOXES

VIDEO = "Suturing_B001"


def _first_video_frames(store):
    return store.read(lambda s: s.scalar(
        select(func.count()).select_from(Frame).join(Video).where(Video.name == VIDEO)))


def test_florence_detector_loads_the_folder_and_answers_boxes(tiny_florence_dir, ingested_store):
    from labeltool.store.videos import frame_rgb

    rgb = ingested_store.read(lambda s: frame_rgb(s, s.scalar(select(Frame.id).order_by(Frame.id.desc()))))
    det = FlorenceDetector.from_pretrained(str(tiny_florence_dir), device="cpu", num_beams=1, max_new_tokens=40)
    (boxes,) = det.detect([rgb])
    assert len(boxes) == 2
    for got, want in zip(sorted(b.xyxy for b in boxes), sorted(TAUGHT_BOXES)):
        assert np.allclose(got, want, atol=2.0)  # Florence-2's 1000 location bins
    assert det.entry["revision"].startswith("local:")


def test_image_mode_end_to_end_into_the_store(tiny_florence_dir, tiny_sam2_dir, ingested_store):
    proposer = build_proposer("florence-sam2", florence=str(tiny_florence_dir), sam2=str(tiny_sam2_dir),
                              device="cpu", batch_size=3, max_new_tokens=40, prompt="surgical tools")
    summary = run_proposer(ingested_store, proposer, videos=[VIDEO])
    n = _first_video_frames(ingested_store)
    assert n >= 20 and summary.frames_done == n and not summary.resumed
    run = ingested_store.read(lambda s: s.scalars(select(Run)).one())
    assert run.proposer == "florence-sam2" and run.prompt == "surgical tools" and run.status == "finished"
    assert set(run.model_ids) == {"florence", "sam2"}
    assert run.model_ids["sam2"]["id"] == str(tiny_sam2_dir) and run.model_ids["sam2"]["revision"].startswith("local:")
    assert "device" not in run.params and run.params["video_mode"] is False and run.frames_done == n
    labels = ingested_store.read(lambda s: list(s.scalars(select(Label))))
    assert len(labels) == 2 * n
    assert {lab.source for lab in labels} == {"florence-sam2"}
    for lab in labels:
        assert (lab.height, lab.width) == (480, 640)
        assert lab.flags["box_source"] in ("florence", "previous", "previous-reinferred", "none")
        assert {"tool_missing", "iou_prev", "tip_jump_px", "reinferred"} <= set(lab.flags) or lab.flags["tool_missing"]
        assert lab.score is None or 0.0 <= lab.score <= 1.0
        if not lab.flags["tool_missing"]:
            assert lab.flags["n_boxes"] == 2 and lab.area > 0
    # the taught boxes reach the labels: left box on the left, right box on the right
    first = [lab for lab in labels if lab.flags.get("iou_prev") is None and not lab.flags["tool_missing"]]
    assert {lab.tool: tuple(lab.flags["box_xyxy"]) for lab in first} == {
        "left": pytest.approx(TAUGHT_BOXES[0], abs=2.0), "right": pytest.approx(TAUGHT_BOXES[1], abs=2.0)}
    again = run_proposer(ingested_store, build_proposer(
        "florence-sam2", florence=str(tiny_florence_dir), sam2=str(tiny_sam2_dir), device="cpu", batch_size=1,
        max_new_tokens=40, prompt="surgical tools"), videos=[VIDEO])
    assert again.resumed and again.frames_done == 0  # batch size is not part of the run identity


def test_video_mode_runs_keyframes_and_propagation(tiny_florence_dir, tiny_sam2_dir, ingested_store):
    proposer = build_proposer("florence-sam2", florence=str(tiny_florence_dir), sam2=str(tiny_sam2_dir),
                              device="cpu", video_mode=True, keyframe_every=3, max_new_tokens=40)
    summary = run_proposer(ingested_store, proposer, videos=[VIDEO], max_frames=7)
    assert summary.frames_done == 7
    props = ingested_store.read(lambda s: list(s.scalars(select(Proposal))))
    assert len(props) == 14
    flags = [p.payload["flags"] for p in props]
    assert all("keyframe" in f for f in flags)
    assert any(f["keyframe"] for f in flags)
    run = ingested_store.read(lambda s: s.scalars(select(Run)).one())
    assert run.params["video_mode"] is True and run.params["keyframe_every"] == 3 and run.status == "running"


def test_missing_weights_is_one_line_naming_the_model_and_the_option(tiny_sam2_dir):
    with pytest.raises(MissingWeightsError) as err:
        build_proposer("florence-sam2", florence="florence-community/Florence-2-base", sam2=str(tiny_sam2_dir),
                       device="cpu")
    msg = str(err.value)
    assert "florence-community/Florence-2-base" in msg and "--florence" in msg and "\n" not in msg


def test_cli_missing_weights_prints_one_line(db_url):
    result = CliRunner().invoke(cli, ["--db", db_url, "propose", "--proposer", "florence-sam2", "--device", "cpu"])
    assert result.exit_code == 1, result.output
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert lines == [lines[0]] and lines[0].startswith("Error: weights for 'florence-community/Florence-2-base'")
    assert "--florence" in lines[0] and "Traceback" not in result.output


def test_cli_runs_florence_sam2_from_folders(tiny_florence_dir, tiny_sam2_dir, ingested_store):
    url = ingested_store.url.replace("***", "")
    cmd = [sys.executable, "-m", "labeltool.cli", "--db", url, "propose", "--proposer", "florence-sam2",
           "--florence", str(tiny_florence_dir), "--sam2", str(tiny_sam2_dir), "--device", "cpu",
           "--video", VIDEO, "--max-frames", "3", "--batch-size", "2", "--prompt", "surgical tools"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "run 1 (florence-sam2) started: 3 frames proposed" in done.stdout
    assert "frame/s" in done.stderr  # the progress bar
