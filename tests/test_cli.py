"""The thin CLI: exit codes, one-line errors, JSON status, users."""

import json
import subprocess
import sys

from click.testing import CliRunner

from labeltool.cli import cli
from tests.ingest.builders import make_jigsaws


def invoke(*args, input=None):
    result = CliRunner().invoke(cli, list(args), input=input, catch_exceptions=False)
    return result


def test_ingest_status_json_and_users(tmp_path, db_url):
    root = make_jigsaws(tmp_path / "d", {"Suturing_B001": 10})
    r = invoke("--db", db_url, "ingest", str(root))
    assert r.exit_code == 0, r.output
    assert "added 1" in r.output
    r = invoke("--db", db_url, "status", "--json")
    assert r.exit_code == 0, r.output
    status = json.loads(r.output)
    assert status["videos"] == 1 and status["frames"] == 5
    assert status["per_video"][0]["skill"] == "N"
    r = invoke("--db", db_url, "users", "add", "ana", "--role", "resident", input="s3cret-pass\n")
    assert r.exit_code == 0, r.output
    r = invoke("--db", db_url, "users", "add", "ana", "--role", "lead", input="s3cret-pass\n")
    assert r.exit_code == 1 and "already exists" in r.output
    r = invoke("--db", db_url, "users", "add", "bob", "--role", "resident", input="short\n")
    assert r.exit_code == 1 and "at least 8" in r.output
    r = invoke("--db", db_url, "users", "list")
    assert "ana" in r.output and "resident" in r.output and "bob" not in r.output
    r = invoke("--db", db_url, "db", "upgrade")
    assert r.exit_code == 0 and "revision" in r.output


def test_user_errors_are_one_line_without_traceback(tmp_path):
    bad_db = f"sqlite:///{tmp_path / 'missing' / 'x.db'}"
    proc = subprocess.run(
        [sys.executable, "-m", "labeltool.cli", "--db", bad_db, "status"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "does not exist; create it first" in proc.stderr


def test_failed_video_sets_exit_code(tmp_path, db_url):
    root = make_jigsaws(tmp_path / "d", {"Suturing_B001": 10, "Suturing_C001": 10})
    (root / "kinematics" / "AllGestures" / "Suturing_B001.txt").write_text("1 2 3\n")
    r = invoke("--db", db_url, "ingest", str(root))
    assert r.exit_code == 1
    assert "added 1" in r.output and "Suturing_B001.txt:1: expected 76" in r.output
