"""Bad input gives one clear line (exit 1) naming the problem and the fix; no report is written."""

import pytest
from click.testing import CliRunner

from labeltool.cli import cli
from labeltool.ingest import ingest_path
from labeltool.record import LabelStatus
from labeltool.store import Store
from tests.ingest.builders import write_video
from tests.track3d.builders import store_gt_labels


def fails(url, out, *args):
    r = CliRunner().invoke(cli, ["--db", url, "evaluate", "--out", str(out), *args], catch_exceptions=False)
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output
    assert not out.exists(), "nothing may be written on bad input"
    return r.output.strip().splitlines()[-1]


def test_a_video_without_kinematics(tmp_path, db_url):
    folder = tmp_path / "plain"
    write_video(folder / "Suturing_Z001_capture1.avi", 8)
    store = Store.open(db_url)
    assert ingest_path(store, folder).ok
    store.close()
    line = fails(db_url, tmp_path / "out", "--labels", "accepted")
    assert "Suturing_Z001 has no kinematics" in line and "--videos" in line


def test_a_tool_that_is_never_visible(ingested_store, synth_dir, tmp_path):
    store_gt_labels(ingested_store, synth_dir, status=LabelStatus.ACCEPTED, tools=("left",))
    line = fails(ingested_store.url, tmp_path / "out", "--labels", "accepted", "--depth", "gt", "--gt-dir",
                 str(synth_dir), "--fit-frames", "20")
    assert "the right tool is never predicted visible" in line and "--labels accepted" in line


def test_more_fit_frames_than_exist(ingested_store, synth_dir, tmp_path):
    line = fails(ingested_store.url, tmp_path / "out", "--labels", "gt", "--depth", "gt", "--gt-dir", str(synth_dir))
    assert "--fit-frames 1000 but only" in line and "or fewer" in line
    line = fails(ingested_store.url, tmp_path / "out", "--labels", "gt", "--depth", "gt", "--gt-dir", str(synth_dir),
                 "--fit-scope", "video", "--fit-frames", "40")
    assert "in Suturing_B001" in line


def test_pinhole_mode_without_intrinsics(ingested_store, tmp_path):
    line = fails(ingested_store.url, tmp_path / "out", "--labels", "accepted", "--camera", "pinhole")
    assert "pinhole mode needs intrinsics" in line and "Suturing_B001" in line and "--intrinsics" in line


@pytest.mark.parametrize(
    "args, message",
    [
        (["--labels", "gt"], "--labels gt reads the synthetic ground-truth tips; pass --gt-dir"),
        (["--labels", "run:99"], "no run 99; the store has no runs yet"),
        (["--labels", "run:x"], "the run id must be a number"),
        (["--labels", "latest"], "is not a label source; use accepted, run:ID or gt"),
        (["--scaling", "median"], "--scaling median scales about the camera centre"),
        (["--videos", "Suturing_X999"], "no video named Suturing_X999"),
        (["--split", "test"], "no video has split 'test'"),
        (["--camera", "pinhole", "--intrinsics", "700,700"], "is not fx,fy,cx,cy"),
        (["--depth", "gt"], "--depth gt reads the synthetic ground truth; pass --gt-dir"),
    ],
)
def test_other_bad_options(ingested_store, tmp_path, args, message):
    assert message in fails(ingested_store.url, tmp_path / "out", *args)


def test_out_must_be_a_folder(ingested_store, synth_dir, tmp_path):
    target = tmp_path / "report.txt"
    target.write_text("x")
    r = CliRunner().invoke(cli, ["--db", ingested_store.url, "evaluate", "--out", str(target), "--labels", "gt",
                                 "--depth", "gt-tip", "--gt-dir", str(synth_dir), "--fit-frames", "20"])
    assert r.exit_code == 1 and "is a file; pass a folder" in r.output and target.read_text() == "x"
