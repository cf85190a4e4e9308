"""The classical proposer into a real store: rows, provenance, flags, human edits, resume."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from sqlalchemy import func, select

from labeltool.masks import mask_iou
from labeltool.propose.hub import ProposerError
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import run_proposer
from labeltool.record import LabelStatus
from labeltool.store import Store
from labeltool.store.labels import get_label, save_label
from labeltool.store.models import Frame, Label, Proposal, Run, Video
from labeltool.store.users import add_user
from labeltool.store.videos import list_videos
from labeltool.synth import load_ground_truth
from tests.db import copy_db


def _count(store, model, *where):
    return store.read(lambda s: s.scalar(select(func.count()).select_from(model).where(*where)))


@pytest.fixture(scope="module")
def proposed_db(tmp_path_factory, ingested_db):
    """The ingested synthetic store (seed 11) after one classical run."""
    path = copy_db(ingested_db, tmp_path_factory.mktemp("proposed") / "store.db")
    store = Store.open(f"sqlite:///{path}")
    summary = run_proposer(store, build_proposer("classical"))
    assert summary.frames_done == _count(store, Frame)
    store.close()
    return path


# Blind seed of the jigsaws-scene accuracy tests, chosen before the background-model proposer
# was developed (on seeds 31-35 only) and not rendered until its last change.
JIGSAWS_BLIND_SEED = 7319
# Trials long enough for a temporal background (a real Suturing trial lasts minutes; in a few
# seconds a paused tool covers its pixels in most frames), rendered at the stored 15 fps.
BLIND_TRIALS, BLIND_SECONDS = 2, 12.0


@pytest.fixture(scope="module")
def blind(tmp_path_factory):
    """``(store, dataset dir)``: two 12-second jigsaws-look videos of the blind seed, proposed."""
    from labeltool.ingest import ingest_path
    from labeltool.synth import generate_dataset

    root = tmp_path_factory.mktemp("blind")
    generate_dataset(root / "data", n_videos=BLIND_TRIALS, seed=JIGSAWS_BLIND_SEED, duration_s=BLIND_SECONDS,
                     fps=15.0, scene="jigsaws")
    store = Store.open(f"sqlite:///{root / 'store.db'}")
    assert ingest_path(store, root / "data").ok
    run_proposer(store, build_proposer("classical"))
    yield store, root / "data"
    store.close()


@pytest.fixture
def proposed(proposed_db):
    store = Store.open(f"sqlite:///{proposed_db}")
    yield store
    store.close()


def test_run_is_recorded_with_provenance_and_flags(proposed):
    frames = _count(proposed, Frame)
    assert _count(proposed, Label) == 2 * frames and _count(proposed, Proposal) == 2 * frames
    run = proposed.read(lambda s: s.scalars(select(Run)).one())
    assert run.proposer == "classical" and run.status == "finished" and run.finished_at is not None
    assert run.code_version.startswith("0.1.0") and run.params
    labels = proposed.read(lambda s: list(s.scalars(select(Label))))
    assert {lab.source for lab in labels} == {"classical"} and {lab.run_id for lab in labels} == {run.id}
    assert all(lab.status == "proposed" and lab.version == 1 for lab in labels)
    for key in ("tool_missing", "iou_prev", "tip_jump_px"):
        assert all(key in lab.flags for lab in labels), key
    scores = [lab.score for lab in labels if lab.score is not None]
    assert scores and all(0.0 <= s <= 1.0 for s in scores)


# The target on the jigsaws look is a median mask IoU >= 0.80 and a median tip error
# <= 6 px per tool. The weight-free proposer does not reach it (README, docs/propose.md:
# blind seed 7319 measured median IoU 0.571 / 0.717 and tip error 20.5 / 37.8 px, left / right); these
# tests assert what it does guarantee, so that it cannot get worse unnoticed.
GUARANTEED_IOU = 0.50
GUARANTEED_TIP_PX = 45.0


def _blind_scores(blind) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    proposed, synth_dir = blind
    ious: dict[str, list[float]] = {"left": [], "right": []}
    errors: dict[str, list[float]] = {"left": [], "right": []}
    rows = proposed.read(lambda s: [(v.name, [(f.id, f.source_index) for f in v.frames]) for v in list_videos(s)])
    for name, frames in rows:
        gt = load_ground_truth(synth_dir, name)
        for fid, src in frames:
            for ti, tool in enumerate(("left", "right")):
                rec = proposed.read(lambda s, fid=fid, tool=tool: get_label(s, fid, tool))
                truth = gt.mask(src, ti)
                if truth.sum() >= 50:  # tool (nearly) out of frame otherwise
                    ious[tool].append(mask_iou(rec.mask, truth))
                if gt.visible[src, ti]:
                    errors[tool].append(float("inf") if rec.tip_xy is None else
                                        float(np.hypot(*(np.array(rec.tip_xy) - gt.tip_xy[src, ti]))))
    return ious, errors


def test_classical_masks_on_the_jigsaws_look(blind):
    """Median mask IoU per tool on videos of a seed the proposer was not tuned on."""
    ious, _ = _blind_scores(blind)
    for tool, values in ious.items():
        print(f"{tool}: median IoU {np.median(values):.3f}, p10 {np.percentile(values, 10):.3f}")
    for tool, values in ious.items():
        assert len(values) > 100
        assert np.median(values) >= GUARANTEED_IOU, (tool, np.median(values))


def test_classical_tips_on_the_jigsaws_look(blind):
    """Median tip error per tool (visible tips) on the untuned seed; default rule."""
    _, errors = _blind_scores(blind)
    for tool, values in errors.items():
        print(f"{tool}: median {np.median(values):.2f} px, p95 {np.percentile(values, 95):.2f} px")
    for tool, values in errors.items():
        assert len(values) > 100
        assert np.median(values) <= GUARANTEED_TIP_PX, (tool, np.median(values))


def test_resumed_run_hands_the_previous_frame_over(ingested_store):
    """Stopped part-way, the continuation computes its first frame's flags against the last stored one."""
    first = run_proposer(ingested_store, build_proposer("classical"), videos=["Suturing_B001"], max_frames=7)
    assert first.frames_done == 7
    rest = run_proposer(ingested_store, build_proposer("classical"), videos=["Suturing_B001"])
    assert rest.resumed and rest.frames_skipped == 7
    fid = ingested_store.read(lambda s: s.scalar(
        select(Frame.id).join(Video, Video.id == Frame.video_id).where(Video.name == "Suturing_B001", Frame.index == 7)))
    rec = ingested_store.read(lambda s: get_label(s, fid, "left"))
    assert rec.flags["iou_prev"] is not None and rec.flags["iou_prev"] > 0.5
    run = ingested_store.read(lambda s: s.scalars(select(Run)).one())
    frames = ingested_store.read(lambda s: s.scalar(select(Video.frame_count).where(Video.name == "Suturing_B001")))
    assert run.frames_done == frames and run.status == "finished"


def test_a_resumed_run_gives_what_an_uninterrupted_run_gives(ingested_store):
    """The background model comes from frames spread over the whole video, whichever frames
    are still to do, so stopping and continuing changes nothing."""
    video = ["Suturing_C001"]
    run_proposer(ingested_store, build_proposer("classical"), videos=video, max_frames=9)
    resumed = run_proposer(ingested_store, build_proposer("classical"), videos=video)
    fresh = run_proposer(ingested_store, build_proposer("classical"), videos=video, new_run=True)
    assert resumed.resumed and resumed.run_id != fresh.run_id

    def payloads(run_id):
        rows = ingested_store.read(lambda s: s.execute(
            select(Proposal.frame_id, Proposal.tool, Proposal.payload).where(Proposal.run_id == run_id)).all())
        return {(f, t): (p["rle"], p["tip_xy"]) for f, t, p in rows}

    first, second = payloads(resumed.run_id), payloads(fresh.run_id)
    assert len(first) == 2 * ingested_store.read(lambda s: s.scalar(
        select(Video.frame_count).where(Video.name == video[0])))
    assert first == second


def test_classical_needs_the_video_before_its_frames():
    from labeltool.propose.base import VideoInfo

    proposer = build_proposer("classical")
    proposer.start_video(VideoInfo(video_id=1, name="v", size_wh=(64, 48), fps=15.0, frame_count=1))
    with pytest.raises(ProposerError, match="prepare_video"):
        list(proposer.propose([(0, np.zeros((48, 64, 3), np.uint8))]))


def test_rerun_continues_and_never_replaces_human_edits(proposed):
    fid = proposed.read(lambda s: s.scalar(select(Frame.id).order_by(Frame.id)))
    user = proposed.write(lambda s: add_user(s, "ana", "resident", "password1")).id
    current = proposed.read(lambda s: get_label(s, fid, "left"))
    fixed = current.with_changes(status=LabelStatus.ACCEPTED, source="human", score=None)
    proposed.write(lambda s: save_label(s, fixed, frame_id=fid, expected_version=current.version, user_id=user))

    again = run_proposer(proposed, build_proposer("classical"))
    assert again.resumed and again.frames_done == 0 and again.frames_skipped == _count(proposed, Frame)

    fresh = run_proposer(proposed, build_proposer("classical"), new_run=True)
    assert fresh.outcomes.get("kept-human") == 1
    kept = proposed.read(lambda s: get_label(s, fid, "left"))
    assert kept.status is LabelStatus.ACCEPTED and kept.author == "ana"
    assert _count(proposed, Proposal, Proposal.frame_id == fid, Proposal.tool == "left") == 2


def test_unknown_proposer_and_options_are_clear_errors():
    with pytest.raises(ProposerError, match="unknown proposer 'magic'; choose one of"):
        build_proposer("magic")
    with pytest.raises(ProposerError, match="tip rule|does not take"):
        build_proposer("classical", tip_rule="nowhere")


def test_sigkill_mid_run_then_rerun_completes_without_duplicates(ingested_store):
    url = ingested_store.url.replace("***", "")
    cmd = [sys.executable, "-m", "labeltool.cli", "--db", url, "propose", "--proposer", "classical"]
    total = _count(ingested_store, Frame)
    for delay_frames in (5, 40):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while _count(ingested_store, Proposal) < 2 * delay_frames and time.monotonic() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        n = _count(ingested_store, Proposal)
        assert n % 2 == 0 and n < 2 * total  # whole frames only: both tools commit together
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "continued" in done.stdout
    assert _count(ingested_store, Proposal) == 2 * total
    assert _count(ingested_store, Run) == 1
    dupes = ingested_store.read(lambda s: s.execute(
        select(Proposal.frame_id, Proposal.tool, func.count()).group_by(Proposal.frame_id, Proposal.tool)
        .having(func.count() > 1)).all())
    assert dupes == []
