"""The area commands' own logic: option defaults from the vocabulary, refusals before any work,
a propose run that resumes, the review tables."""

from __future__ import annotations

from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.commands.review import _echo_table, _split_names
from labeltool.record import LabelStatus


def _run(*args: str):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def test_export_takes_the_vocabularys_exportable_labels_by_default():
    export = cli.commands["export"].commands["coco"]
    (status,) = [p for p in export.params if p.name == "statuses"]
    assert tuple(status.default) == ("accepted",) == tuple(LabelStatus.values(LabelStatus.EXPORTABLE - {LabelStatus.ABSENT}))
    r = CliRunner().invoke(cli, ["export", "coco", "out", "--status", "rejected"])
    assert r.exit_code == 2 and "'rejected' is not one of 'accepted', 'corrected', 'proposed'" in r.output


def test_propose_runs_then_resumes_and_refuses_an_unknown_proposer(ingested_store):
    url = ingested_store.url
    first = _run("--db", url, "propose", "--video", "Suturing_B001", "--max-frames", "3")
    assert first.exit_code == 0 and "run 1 (classical) started: 3 frames proposed, 0 already done" in first.output
    again = _run("--db", url, "propose", "--video", "Suturing_B001", "--max-frames", "2")
    assert "run 1 (classical) continued: 2 frames proposed, 3 already done" in again.output, again.output
    bad = CliRunner().invoke(cli, ["--db", url, "propose", "--proposer", "nope"])
    assert bad.exit_code == 1 and "unknown proposer 'nope'; choose one of classical, florence-sam2, yolo" in bad.output


def test_evaluate_refuses_a_file_as_its_report_folder(tmp_path):
    target = tmp_path / "report.txt"
    target.write_text("not a folder")
    r = CliRunner().invoke(cli, ["--db", f"sqlite:///{tmp_path / 's.db'}", "evaluate", "--out", str(target)])
    assert r.exit_code == 1 and "is a file; pass a folder for the report" in r.output
    assert not (tmp_path / "s.db").exists()  # refused before the store was opened


def test_assign_needs_both_reassign_and_to(tmp_path):
    r = CliRunner().invoke(cli, ["--db", f"sqlite:///{tmp_path / 's.db'}", "assign", "--reassign", "Suturing_B001"])
    assert r.exit_code == 2 and "--reassign VIDEO needs --to USER" in r.output


def test_review_helpers_split_names_and_align_tables(capsys):
    assert _split_names(("ana, ben", "", "cleo,")) == ("ana", "ben", "cleo")
    _echo_table([{"video": "Suturing_B001", "to_do": 5}, {"video": "C", "to_do": None}], ["video", "to_do"])
    assert capsys.readouterr().out.splitlines() == ["video          to_do", "Suturing_B001  5", "C              -"]
