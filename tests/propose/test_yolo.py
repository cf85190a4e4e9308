"""The yolo proposer: a YOLO-seg .pt (random yolo11n-seg here) into the store."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from labeltool.propose.hub import ProposerError
from labeltool.propose.registry import build_proposer
from labeltool.propose.runner import run_proposer
from labeltool.propose.yolo import class_to_tool
from labeltool.store.models import Proposal, Run


@pytest.mark.parametrize(
    "names, expect",
    [
        ({0: "left_tool", 1: "right_tool"}, {0: "left", 1: "right"}),  # the export's class names
        ({0: "right_tool", 1: "left_tool"}, {0: "right", 1: "left"}),  # names win over order
        ({0: "tool_a", 1: "tool_b"}, {0: "left", 1: "right"}),  # unnamed: index 0 = left
    ],
)
def test_class_to_tool(names, expect):
    assert class_to_tool(names) == expect


def test_random_yolo_seg_runs_into_the_store(yolo_weights, ingested_store):
    proposer = build_proposer("yolo", weights=str(yolo_weights), device="cpu", conf=0.001, batch_size=2)
    summary = run_proposer(ingested_store, proposer, videos=["Suturing_C001"], max_frames=3)
    assert summary.frames_done == 3
    run = ingested_store.read(lambda s: s.scalars(select(Run)).one())
    assert run.model_ids["yolo"]["id"] == str(yolo_weights)
    assert run.model_ids["yolo"]["revision"].startswith("sha256:") and run.params["conf"] == 0.001
    props = ingested_store.read(lambda s: list(s.scalars(select(Proposal))))
    assert len(props) == 6 and {p.payload["source"] for p in props} == {"yolo"}
    found = [p for p in props if not p.payload["flags"]["tool_missing"]]
    assert found, "a random model at conf 0.001 still answers masks"
    for p in found:
        assert p.area > 0 and 0.0 <= p.score <= 1.0 and p.payload["flags"]["yolo_class"] in (0, 1)
        assert p.payload["rle"]["size"] == [480, 640]


def test_yolo_needs_existing_weights(tmp_path, yolo_env):
    with pytest.raises(ProposerError, match="needs --model ID_OR_NAME .* or --weights PATH"):
        build_proposer("yolo")
    with pytest.raises(ProposerError, match=r"YOLO weights .*missing\.pt not found; pass --weights PATH"):
        build_proposer("yolo", weights=str(tmp_path / "missing.pt"))
