"""The loop on a real store: train, propose with the model, `labeltool sample --rank uncertainty`, correct.

The trained store (tests/learn/conftest.py): every frame of Suturing_B001 and Suturing_C001
curated and accepted, Suturing_D001 unlabelled, and the learned model ``quick`` trained on
B001. The model proposes for C001 and D001 with the real ``learned`` proposer; the ranking
must read exactly those proposals, skip the finished video and follow the residents' work.
"""

from __future__ import annotations

import json

from click.testing import CliRunner
from sqlalchemy import select

from labeltool.cli import cli
from labeltool.curate.queue import frame_items, queue_order
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import run_proposer
from labeltool.record import LabelStatus
from labeltool.sample.strata import ProposalSignal, frame_difficulty
from labeltool.store.labels import get_label, save_label
from labeltool.store.models import Frame, FrameSelection, Proposal, Video

N = 6


def _sample(store, *args):
    r = CliRunner().invoke(cli, ["--db", store.url, "sample", "--rank", "uncertainty", "--model", "quick",
                                 "--frames-per-video", str(N), "--json", *args], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def _uncertainty_from_proposals(store, run_id: int, video: str) -> dict[int, float]:
    rows = store.read(lambda s: list(s.execute(
        select(Frame.index, Proposal.tool, Proposal.score, Proposal.payload).join(Frame, Frame.id == Proposal.frame_id)
        .join(Video, Video.id == Frame.video_id).where(Proposal.run_id == run_id, Video.name == video))))
    by_frame: dict[int, list[ProposalSignal]] = {}
    for index, tool, score, payload in rows:
        by_frame.setdefault(index, []).append(
            ProposalSignal.from_flags(frame_index=index, tool=tool, score=score, flags=payload.get("flags")))
    return {i: frame_difficulty(signals) for i, signals in by_frame.items()}


def test_rank_uncertainty_reads_the_models_proposals_and_follows_the_corrections(trained_store):
    summary = run_proposer(trained_store, build_proposer("learned", model="quick", store=trained_store),
                           videos=["Suturing_C001", "Suturing_D001"])
    assert summary.frames_done == 60
    truth = _uncertainty_from_proposals(trained_store, summary.run_id, "Suturing_D001")
    assert len(truth) == 30 and len(set(round(v, 4) for v in truth.values())) > 10, "a real spread of doubts"

    out = _sample(trained_store, "--batch", "first")
    rows = {r["video"]: r for r in out["videos"]}
    assert set(rows) == {"Suturing_C001", "Suturing_D001"}, "B001 has no proposal of the model"
    assert (rows["Suturing_C001"]["remaining"], rows["Suturing_C001"]["selected"]) == (0, 0), "curated: done"
    assert (rows["Suturing_D001"]["remaining"], rows["Suturing_D001"]["ranked"]) == (30, 30)
    picks = out["frames"]["Suturing_D001"]
    assert len(picks) == N and [p["uncertainty"] for p in picks] == sorted((p["uncertainty"] for p in picks),
                                                                           reverse=True)
    top = max(truth, key=lambda i: (truth[i], -i))
    assert picks[0]["index"] == top and abs(picks[0]["uncertainty"] - truth[top]) < 1e-4
    for p in picks:
        assert abs(p["uncertainty"] - truth[p["index"]]) < 1e-4
    assert all(abs(a["index"] - b["index"]) >= 2 for a in picks for b in picks if a is not b)
    not_picked = {i for i in truth if i not in {p["index"] for p in picks}}
    far = [i for i in not_picked if all(abs(i - p["index"]) >= 2 for p in picks)]
    assert all(truth[i] <= picks[-1]["uncertainty"] + 1e-4 for i in far), "no more uncertain frame left behind"

    # A resident finishes the model's least sure frame; the next ranking no longer offers it.
    def finish(session):
        frame = session.scalar(select(Frame).join(Video).where(Video.name == "Suturing_D001", Frame.index == top))
        for tool in ("left", "right"):
            current = get_label(session, frame.id, tool)
            save_label(session, current.with_changes(status=LabelStatus.ACCEPTED), frame_id=frame.id,
                       expected_version=current.version, user_id=None, action="accept")
        return frame.video_id

    video_id = trained_store.write(finish)
    again = _sample(trained_store, "--batch", "second", "--videos", "Suturing_D001")
    assert again["videos"][0]["remaining"] == 29
    second = [p["index"] for p in again["frames"]["Suturing_D001"]]
    assert top not in second and second[0] == max(set(truth) - {top}, key=lambda i: (truth[i], -i))
    batches = trained_store.read(lambda s: sorted(set(s.scalars(select(FrameSelection.batch)))))
    assert batches == ["first", "second"]
    order = [it.index for it in queue_order(trained_store.read(lambda s: frame_items(s, video_id, 0)))]
    assert order[:N] == second, "the queue serves the newest ranking first, most uncertain first"
