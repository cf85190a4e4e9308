"""`labeltool sample --rank uncertainty` on a small store whose model proposals are known exactly.

One video of 10 frames (16x16) and a learned model ``m`` (its weights are never read here)
whose run proposed both tools of every frame with the scores and flags of :data:`SIGNALS`;
an older ``classical`` run is far less sure of frames 0-2 and must be ignored. Frames 7 and 8
are finished by a person (accepted / absent); frame 4 is half-finished (one tool accepted).
"""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner
from sqlalchemy import func, select

from labeltool.cli import cli
from labeltool.curate.queue import frame_items, queue_order
from labeltool.record import LabelRecord, LabelStatus
from labeltool.sample import SampleError
from labeltool.sample.strata import ProposalSignal, frame_difficulty
from labeltool.sample.uncertainty import UncertaintyOptions, rank_video, run_uncertainty
from labeltool.store import Store
from labeltool.store.labels import apply_proposal, get_label, save_label
from labeltool.store.models import FrameSelection, Run
from labeltool.store.models_registry import register_model
from labeltool.store.videos import get_video
from tests.sample.builders import H, VideoSpec, W, add_videos, tool_mask

VIDEO = "Suturing_B001"
# frame -> (score, iou_prev, tip_jump_px) of the model's proposal, the same for both tools
SIGNALS = {0: (0.95, None, None), 1: (0.9, 0.95, 1.0), 2: (0.5, 0.4, 12.0), 3: (0.6, 0.5, 10.0),
           4: (0.3, 0.2, 20.0), 5: (0.92, 0.9, 2.0), 6: (0.4, 0.3, 16.0), 7: (0.1, 0.1, 20.0),
           8: (0.2, 0.1, 20.0), 9: (0.85, 0.8, 4.0)}


def _uncertainty(frame: int) -> float:
    score, iou, jump = SIGNALS[frame]
    parts = [1 - score, 0.0] + ([] if iou is None else [1 - iou]) + ([] if jump is None else [jump / 20])
    return sum(parts) / len(parts)  # mean of 1 - score, tool_missing (0), 1 - iou_prev, jump / 20 px


def _build(store: Store) -> int:
    add_videos(store, [VideoSpec(VIDEO, "B", difficulty=0.9, frames=10)], proposer="classical")

    def work(s):
        model = register_model(s, kind="learned", weights=b"weights", size_wh=(W, H), code_version="test",
                               train_labels={}, params={}, train_seconds=1.0, validation={}, name="m")
        run = Run(proposer="learned", code_version="test", status="finished",
                  model_ids={"learned": {"id": f"model:{model.id}", "name": "m", "revision": "x"}})
        s.add(run)
        s.flush()
        for frame in get_video(s, VIDEO).frames:
            score, iou, jump = SIGNALS[frame.index]
            for tool, x0 in (("left", 1), ("right", 9)):
                rec = LabelRecord.from_mask(tool_mask(x0, x0 + 5), tool=tool, tip_xy=(x0 + 4.0, 9.0), score=score,
                                            source="learned",
                                            flags={"iou_prev": iou, "tip_jump_px": jump, "tool_missing": False})
                apply_proposal(s, rec, frame_id=frame.id, run_id=run.id)
        frames = {f.index: f.id for f in get_video(s, VIDEO).frames}
        done = {7: ("accept", "accept"), 8: ("accept", "absent"), 4: ("accept", None)}
        for index, actions in done.items():
            for tool, action in zip(("left", "right"), actions):
                if action is None:
                    continue
                current = get_label(s, frames[index], tool)
                rec = (current.with_changes(status=LabelStatus.ACCEPTED) if action == "accept" else
                       LabelRecord.absent(tool=tool, size_hw=(H, W), status=LabelStatus.ABSENT))
                save_label(s, rec, frame_id=frames[index], expected_version=current.version, user_id=None,
                           action=action)
        return model.id

    return store.write(work)


@pytest.fixture
def ranked_store(tmp_path):
    store = Store.open(f"sqlite:///{tmp_path / 'ranked.db'}")
    _build(store)
    yield store
    store.close()


def test_uncertainty_is_the_one_frame_difficulty_formula():
    for frame, (score, iou, jump) in SIGNALS.items():
        signals = [ProposalSignal.from_flags(frame_index=frame, tool=t, score=score,
                                             flags={"iou_prev": iou, "tip_jump_px": jump}) for t in ("left", "right")]
        assert frame_difficulty(signals) == pytest.approx(_uncertainty(frame))


def test_rank_video_skips_done_frames_and_keeps_a_gap():
    statuses = {7: {"left": "accepted", "right": "accepted"}, 8: {"left": "accepted", "right": "absent"},
                4: {"left": "accepted", "right": "proposed"}}
    values = {i: _uncertainty(i) for i in SIGNALS}
    remaining, ranked, picks = rank_video(10, statuses, values, n=4)
    assert (remaining, ranked) == (8, 8)
    # by uncertainty: 4 (0.625), 6 (0.525), 2 (0.425), 3 (0.35), 9 (0.1375), 5, 1, 0 (0.025);
    # 3 lies next to 2 and 4, so 9 comes first; 3, 5 and 1 only once the others have run out
    assert [p.frame_index for p in picks] == [4, 6, 2, 9]
    assert [p.reason for p in picks] == ["uncertain"] * 4
    assert picks[0].difficulty == pytest.approx(_uncertainty(4), abs=1e-4)
    assert [p.frame_index for p in rank_video(10, statuses, values, n=8)[2]] == [4, 6, 2, 9, 0, 3, 5, 1]


def test_rank_uncertainty_writes_one_batch_that_the_queue_serves_first(ranked_store):
    plan = run_uncertainty(ranked_store, UncertaintyOptions(frames_per_video=3, batch="unsure"))
    assert plan.model.name == "m" and len(plan.run_ids) == 1
    (video,) = plan.videos
    assert (video.remaining, video.ranked) == (8, 8), "frames 7 and 8 are finished; 4 is only half done"
    assert [p.frame_index for p in video.picks] == [4, 6, 2], "the classical run's doubts do not count"
    rows = ranked_store.read(lambda s: sorted(s.execute(select(FrameSelection.batch, FrameSelection.reason,
                                                               FrameSelection.difficulty)).all()))
    assert [r[:2] for r in rows] == [("unsure", "uncertain")] * 3
    assert sorted(r[2] for r in rows) == pytest.approx(sorted(_uncertainty(i) for i in (4, 6, 2)), abs=1e-4)
    vid = ranked_store.read(lambda s: get_video(s, VIDEO).id)
    order = [it.index for it in queue_order(ranked_store.read(lambda s: frame_items(s, vid, 0)))]
    assert order[:3] == [4, 6, 2], "the resident's next frames are the model's least sure ones"
    with pytest.raises(SampleError, match="already exists"):
        run_uncertainty(ranked_store, UncertaintyOptions(batch="unsure"))


@pytest.mark.parametrize("options, message", [
    (UncertaintyOptions(model="nope"), "no model 'nope'"),                   # unknown model
    (UncertaintyOptions(videos=("Suturing_Z009",)), "no video"),             # unknown video
    (UncertaintyOptions(frames_per_video=0), "at least 1"),                  # nothing to pick
])
def test_bad_requests_name_the_fix_and_write_nothing(ranked_store, options, message):
    with pytest.raises(Exception, match=message):
        run_uncertainty(ranked_store, options)
    assert ranked_store.read(lambda s: s.scalar(select(func.count()).select_from(FrameSelection))) == 0


def test_a_model_that_proposed_nothing_is_refused(ranked_store):
    ranked_store.write(lambda s: register_model(s, kind="learned", weights=b"w2", size_wh=(W, H),
                                                code_version="test", train_labels={}, params={}, train_seconds=1.0,
                                                validation={}, name="fresh"))
    with pytest.raises(SampleError, match="proposed nothing yet.*--model fresh"):
        run_uncertainty(ranked_store, UncertaintyOptions())  # the latest model is "fresh"


def test_cli_rank_uncertainty(ranked_store):
    def invoke(*args):
        return CliRunner().invoke(cli, ["--db", ranked_store.url, "sample", *args], catch_exceptions=False)

    r = invoke("--rank", "uncertainty", "--model", "m", "--frames-per-video", "2", "--dry-run", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["dry_run"] and [f["index"] for f in out["frames"][VIDEO]] == [4, 6]
    assert out["videos"][0]["remaining"] == 8
    r = invoke("--rank", "uncertainty", "--n", "3")
    assert r.exit_code == 2 and "--n does not apply to --rank uncertainty" in r.output
    r = invoke("--model", "m")
    assert r.exit_code == 2 and "--model does not apply to --rank strata" in r.output
    r = invoke("--rank", "uncertainty", "--videos", VIDEO)
    assert r.exit_code == 0, r.output
    assert "wrote 8 frame selections" in r.output, "8 remaining frames, fewer than the default 20"
