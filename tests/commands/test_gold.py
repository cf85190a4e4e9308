"""`labeltool gold add|list|remove` and `labeltool sample --gold` on the populated curation store."""

from __future__ import annotations

from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.commands.gold import parse_share
from labeltool.curate import actions

B = "Suturing_B001"


def _run(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def _accept(store, user, vid, index):
    view = actions.load_view(store, user, vid, index)
    actions.set_frame_status(store, user, vid, index, view.versions, "accepted")


def test_gold_add_refuses_frames_without_a_reference_then_marks_lists_and_removes(ui_store, users, videos):
    url = ui_store.url
    bad = CliRunner().invoke(cli, ["--db", url, "gold", "add", "--video", B, "--frames", "4-5"])
    assert bad.exit_code == 1 and "frame 4: left is proposed" in bad.output and "correct and accept" in bad.output
    assert "not a frame number" in CliRunner().invoke(cli, ["--db", url, "gold", "add", "--video", B,
                                                            "--frames", "4;5"]).output
    for index in (4, 5):
        _accept(ui_store, users["leo"], videos[B], index)
    ok = _run("--db", url, "gold", "add", "--video", B, "--frames", "4-5", "--by", "leo")
    assert ok.exit_code == 0 and f"{B}: 2 frames marked gold (4, 5)" in ok.output
    again = _run("--db", url, "gold", "add", "--video", B, "--frames", "5")
    assert "0 frames marked gold; already gold: 5" in again.output
    listed = _run("--db", url, "gold", "list")
    assert f"{B}  frame 4  (manual, by leo)" in listed.output and "2 gold frame(s)" in listed.output
    assert "1 frame(s) no longer gold" in _run("--db", url, "gold", "remove", "--video", B, "--frames", "4").output
    assert "1 gold frame(s)" in _run("--db", url, "gold", "list").output


def test_sample_gold_marks_a_share_of_the_reference_frames(ui_store, users, videos):
    assert parse_share("10%") == 0.1 and parse_share("0.25") == 0.25
    bad = CliRunner().invoke(cli, ["--db", ui_store.url, "sample", "--gold", "80%"])
    assert bad.exit_code == 2 and "(0, 50%]" in bad.output
    for index in (1, 9, 17, 25):
        _accept(ui_store, users["leo"], videos[B], index)
    out = _run("--db", ui_store.url, "sample", "--n", "2", "--val", "1", "--gold", "10%", "--include-picked")
    assert out.exit_code == 0, out.output
    assert "gold: marked 3 frame(s) in 1 video(s)" in out.output, out.output
