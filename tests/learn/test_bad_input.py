"""Bad input to `labeltool train` and to proposing with a registered model: one line, store unchanged."""

from __future__ import annotations

import io

import pytest
from click.testing import CliRunner
from sqlalchemy import update

from labeltool.cli import cli
from labeltool.learn.checkpoint import checkpoint_bytes
from labeltool.learn.net import NetConfig, ToolNet
from labeltool.store.models import Model
from labeltool.store.models_registry import register_model
from tests.reliability.snapshots import store_snapshot


def _register(store, blob: bytes, *, name: str, kind: str = "learned", size_wh=(640, 480)) -> None:
    store.write(lambda s: register_model(s, kind=kind, weights=blob, size_wh=size_wh, code_version="test",
                                         train_labels={}, params={}, train_seconds=0.0, validation={}, name=name))


def _tiny_checkpoint(size_wh=(640, 480)) -> bytes:
    net = ToolNet(NetConfig(in_channels=5, widths=(4, 8, 8, 8)))
    return checkpoint_bytes(net, work_wh=(32, 24), background=False, size_wh=size_wh)


def _torch_bytes(obj) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _prepare(store, case: str) -> None:
    if case == "corrupt-hash":
        store.write(lambda s: s.execute(update(Model).where(Model.name == "quick").values(weights=b"\x00" * 64)))
    elif case == "other-format":
        _register(store, _torch_bytes({"model": [1, 2, 3], "train_args": {"task": "segment"}}), name="bad")
    elif case == "pickled":
        import collections

        _register(store, _torch_bytes(collections.OrderedDict(a=collections.Counter("ab"))), name="bad")
    elif case == "truncated":
        _register(store, _tiny_checkpoint()[:300], name="bad")
    elif case == "frame-size":
        _register(store, _tiny_checkpoint((320, 240)), name="bad", size_wh=(320, 240))
    elif case == "wrong-kind":
        _register(store, b"not a yolo file", name="bad", kind="yolo")


PROPOSE = ["propose", "--proposer", "learned", "--video", "Suturing_D001"]
CASES = [
    # (case, command, expected message part)
    ("no-model", [*PROPOSE, "--model", "99"], "no model '99' in the store"),
    ("no-model-name", [*PROPOSE, "--model", "nope"], "`labeltool models list` shows them"),
    ("no-model-option", PROPOSE, "needs --model ID_OR_NAME"),
    ("yolo-asked-learned-given", ["propose", "--proposer", "yolo", "--model", "quick"], "is a learned model, not yolo"),
    ("wrong-kind", [*PROPOSE, "--model", "bad"], "is a yolo model, not learned"),
    ("corrupt-hash", [*PROPOSE, "--model", "quick"], "are corrupt (SHA-256 mismatch)"),
    ("other-format", [*PROPOSE, "--model", "bad"], "not a labeltool learned model"),
    ("pickled", [*PROPOSE, "--model", "bad"], "not a labeltool learned model"),
    ("truncated", [*PROPOSE, "--model", "bad"], "corrupt or truncated"),
    ("frame-size", [*PROPOSE, "--model", "bad"], "was trained on 320x240 frames but Suturing_D001 is stored at 640x480"),
    ("name-taken", ["train", "--videos", "Suturing_B001", "--steps", "1", "--name", "quick"], "named 'quick' exists"),
    ("digit-name", ["train", "--videos", "Suturing_B001", "--steps", "1", "--name", "42"], "all digits"),
    ("unknown-video", ["train", "--videos", "Suturing_Z009", "--steps", "1"], "no video 'Suturing_Z009'"),
    ("uncurated-video", ["train", "--videos", "Suturing_D001", "--steps", "1"], "not enough curated frames"),
    ("empty-split", ["train", "--split", "test", "--steps", "1"], "no videos in split 'test'"),
    ("weights-missing", ["train", "--kind", "yolo", "--weights", "/nonexistent/best.pt"], "does not exist"),
    ("weights-for-learned", ["train", "--weights", __file__], "--weights is for --kind yolo"),
    ("bad-yolo-weights", ["propose", "--proposer", "yolo", "--weights", "/nonexistent/x.pt"], "not found"),
]


@pytest.mark.parametrize("case, args, message", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_changes_nothing(trained_store, tmp_path, monkeypatch, case, args, message):
    monkeypatch.setenv("LABELTOOL_CACHE", str(tmp_path / "cache"))
    _prepare(trained_store, case)
    before = store_snapshot(trained_store)
    result = CliRunner().invoke(cli, ["--db", trained_store.url, *args])
    assert result.exit_code == 1, result.output
    lines = [ln for ln in result.output.splitlines() if ln.startswith("Error")]
    assert len(lines) == 1 and message in lines[0], result.output
    assert "Traceback" not in result.output
    assert store_snapshot(trained_store) == before


def test_no_curated_labels_says_how_many_are_needed(ingested_store):
    before = store_snapshot(ingested_store)
    result = CliRunner().invoke(cli, ["--db", ingested_store.url, "train", "--steps", "1"])
    assert result.exit_code == 1
    assert "0 frame(s) have both tools accepted or marked absent" in result.output
    assert "need at least 1" in result.output and "labeltool serve" in result.output
    assert store_snapshot(ingested_store) == before
