"""`labeltool sample` and `labeltool assign` through click, on a real store file."""

import json

from click.testing import CliRunner
from sqlalchemy import func, select

from labeltool.cli import cli
from labeltool.store import Store
from labeltool.store.models import Assignment, SamplingDecision


def invoke(*args, input=None):
    return CliRunner().invoke(cli, list(args), input=input, catch_exceptions=False)


def test_sample_dry_run_then_write_then_assign(sample_store):
    db = ["--db", sample_store.url]
    r = invoke(*db, "sample", "--n", "15", "--val", "5", "--seed", "3", "--dry-run", "--frames-per-video", "4")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0].split()[:7] == ["video", "skill", "surgeon", "difficulty", "bin", "stratum", "decision"]
    assert sum(" train " in line for line in lines) == 10 and sum(" val " in line for line in lines) == 5
    assert "picked 15 (10 train, 5 val) over 9 strata (skill x difficulty)" in r.output
    assert "dry run: nothing written" in r.output
    assert sample_store.read(lambda s: s.scalar(select(func.count()).select_from(SamplingDecision))) == 0

    r = invoke(*db, "sample", "--n", "15", "--val", "5", "--seed", "3", "--batch", "first", "--json",
               "--exclude", "Suturing_B001,Suturing_C002", "--exclude", "E003")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["batch"] == "first" and not out["dry_run"] and len(out["videos"]) == 40
    excluded = {v["video"] for v in out["videos"] if v["decision"] == "excluded"}
    assert excluded == {"Suturing_B001", "Suturing_C002", "Suturing_E003"}

    for name in ("ana", "ben"):
        assert invoke(*db, "users", "add", name, "--role", "resident", input="password1\n").exit_code == 0
    r = invoke(*db, "assign", "--residents", "ana,ben")
    assert r.exit_code == 0, r.output
    # 15 videos of 8 frames (the cap of 100 keeps them whole), alternately: 8 and 7 videos
    assert "assigned 15 videos, kept 0; frames per resident: ana 64, ben 56" in r.output
    video = next(line.split()[0] for line in r.output.splitlines() if " ana " in line)
    r = invoke(*db, "assign", "--reassign", video, "--to", "ben")
    assert r.exit_code == 0 and f"{video} lane 0: ana -> ben" in r.output
    s2 = Store.open(sample_store.url)
    assert s2.read(lambda s: s.scalar(select(func.count()).select_from(Assignment).where(Assignment.active.is_(True)))) == 15
    s2.close()


def test_cli_errors_are_one_line(sample_store):
    db = ["--db", sample_store.url]
    r = invoke(*db, "sample", "--n", "99")
    assert r.exit_code == 1 and r.output.startswith("Error: asked for 99 videos but only 40")
    assert "Traceback" not in r.output and len(r.output.strip().splitlines()) == 1
    r = invoke(*db, "sample", "--strata", "skill,colour")
    assert r.exit_code == 2 and "unknown stratum factor(s) colour" in r.output
    r = invoke(*db, "assign", "--residents", "ana")
    assert r.exit_code == 1 and "unknown user 'ana'; add it with: labeltool users add ana" in r.output
    assert invoke(*db, "users", "add", "ana", "--role", "resident", input="password1\n").exit_code == 0
    r = invoke(*db, "assign", "--residents", "ana")
    assert r.exit_code == 1 and "no picked videos in this store; run `labeltool sample` first" in r.output
    r = invoke(*db, "assign", "--reassign", "Suturing_B001")
    assert r.exit_code == 2 and "--reassign VIDEO needs --to USER" in r.output
