"""Ingest round trips and every kind of bad input, on real files and a real SQLite store."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import func, select

from labeltool.ingest import IngestOptions, InputError, ingest_path
from labeltool.ingest.jigsaws import parse_kinematics_text, parse_meta_text
from labeltool.store.models import Frame, Kinematics, Video
from labeltool.store.videos import frame_rgb, get_frame, get_video, kinematics_for_video
from tests.ingest.builders import kinematics_text, make_jigsaws, write_video


def _count(store, model):
    return store.read(lambda s: s.scalar(select(func.count()).select_from(model)))


def test_small_round_trip_resizes_downsamples_and_aligns(store, small_jigsaws):
    summary = ingest_path(store, small_jigsaws.parent)
    assert summary.ok and sorted(summary.added) == ["Suturing_B001", "Suturing_C001"]
    v = store.read(lambda s: get_video(s, "Suturing_B001"))
    assert (v.width, v.height, v.native_width, v.native_height) == (640, 480, 320, 240)
    assert v.native_fps == pytest.approx(30) and v.stored_fps == pytest.approx(15)
    assert v.frame_count == 10 and v.native_frame_count == 20
    assert (v.task, v.surgeon, v.trial, v.skill_level, v.grs_total) == ("Suturing", "B", "B001", "N", 13)
    assert v.grs_scores == [2, 2, 2, 2, 3, 2]
    frame = store.read(lambda s: get_frame(s, v.id, 3))
    assert frame.source_index == 6 and frame.timestamp_s == pytest.approx(6 / 30)
    assert store.read(lambda s: frame_rgb(s, frame.id)).shape == (480, 640, 3)
    idx, xyz = store.read(lambda s: kinematics_for_video(s, v.id))
    assert list(idx) == list(range(10))
    # stored frame 3 = source row 6; PSM-L x is column 39, PSM-R z column 60
    np.testing.assert_allclose(xyz[3, 0], [6 + 0.039, 6 + 0.040, 6 + 0.041])
    np.testing.assert_allclose(xyz[3, 1], [6 + 0.058, 6 + 0.059, 6 + 0.060])
    kin = store.read(lambda s: s.get(Kinematics, frame.id))
    assert len(kin.values) == 76 and kin.values[0] == pytest.approx(6.001)  # MTM-L kept
    assert kin.psm_left_gripper == pytest.approx(6.057) and kin.psm_right_rot[0] == pytest.approx(6.061)


def test_reingest_is_idempotent(store, small_jigsaws):
    ingest_path(store, small_jigsaws.parent)
    frames = _count(store, Frame)
    again = ingest_path(store, small_jigsaws.parent)
    assert again.added == [] and sorted(again.skipped) == ["Suturing_B001", "Suturing_C001"]
    assert _count(store, Frame) == frames


def test_native_size_and_fps_options(store, small_jigsaws):
    ingest_path(store, small_jigsaws, IngestOptions(size_wh=None, fps=None))
    v = store.read(lambda s: get_video(s, "Suturing_B001"))
    assert (v.width, v.height, v.frame_count, v.stored_fps) == (320, 240, 20, 30)


def test_row_count_mismatch_is_handled_by_the_rule(store, tmp_path):
    root = make_jigsaws(tmp_path / "d", {"Suturing_D001": 40, "Suturing_E001": 40},
                        kin_rows={"Suturing_D001": 42, "Suturing_E001": 38})
    summary = ingest_path(store, root)
    assert summary.ok
    assert any("2 trailing kinematics rows" in w for w in summary.warnings)
    assert any("2 frames before the video" in w for w in summary.warnings)
    e = store.read(lambda s: get_video(s, "Suturing_E001"))
    idx, _ = store.read(lambda s: kinematics_for_video(s, e.id))
    assert len(idx) == 19 and e.frame_count == 20  # the last stored frame (source 38) has no row


def _bad_video_cases(tmp_path):
    """(name, how to break the B001 video or its side files, expected message)."""
    def corrupt(task):
        p = task / "video" / "Suturing_B001_capture1.avi"
        p.write_bytes(np.random.default_rng(0).integers(0, 255, 5000, dtype=np.uint8).tobytes())

    def truncated(task):
        p = task / "video" / "Suturing_B001_capture1.avi"
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2])

    def text_as_avi(task):
        (task / "video" / "Suturing_B001_capture1.avi").write_text("this is not a video\n")

    def empty_file(task):
        (task / "video" / "Suturing_B001_capture1.avi").write_bytes(b"")

    def zero_frames(task):
        write_video(task / "video" / "Suturing_B001_capture1.avi", 0)

    def kin(n_cols=76, rows=20, bad=None):
        def go(task):
            text = kinematics_text(rows, n_cols)
            if bad:
                lines = text.splitlines()
                parts = lines[4].split()
                parts[10] = bad
                lines[4] = " ".join(parts)
                text = "\n".join(lines)
            (task / "kinematics" / "AllGestures" / "Suturing_B001.txt").write_text(text)
        return go

    def wrong_video_kin(task):
        kin(rows=200)(task)

    def unknown_skill(task):
        (task / "meta_file_Suturing.txt").write_text(
            "Suturing_B001\t\tX\t\t13\t\t2\t\t2\t\t2\t\t2\t\t3\t\t2\n"
            "Suturing_C001\t\tE\t\t25\t\t4\t\t4\t\t4\t\t4\t\t5\t\t4\n"
        )

    def short_meta(task):
        (task / "meta_file_Suturing.txt").write_text("Suturing_B001\t\tN\t\t13\n"
                                                     "Suturing_C001\t\tE\t\t25\t\t4\t\t4\t\t4\t\t4\t\t5\t\t4\n")

    return [
        ("corrupt bytes", corrupt, "not a readable video|no decodable frames|truncated"),
        ("truncated", truncated, "truncated or corrupt"),
        ("text named .avi", text_as_avi, "not a readable video|no decodable"),
        ("empty file", empty_file, "empty"),
        ("zero frames", zero_frames, "not a readable video|no decodable frames|no frame size"),
        ("75 columns", kin(75), r"Suturing_B001.txt:1: expected 76 kinematic columns, found 75"),
        ("77 columns", kin(77), "found 77"),
        ("NaN value", kin(bad="nan"), r"Suturing_B001.txt:5: column 11 is 'nan'"),
        ("text value", kin(bad="abc"), r"Suturing_B001.txt:5: column 11 is not a number"),
        ("kinematics of another video", wrong_video_kin, "not this video's kinematics"),
        ("unknown skill code", unknown_skill, r"meta_file_Suturing.txt:1: unknown skill level 'X'"),
        ("meta line too short", short_meta, r"meta_file_Suturing.txt:1: expected 9 tab-separated fields"),
    ]


@pytest.mark.parametrize("case", range(12))
def test_bad_input_fails_that_video_only_and_leaves_store_unchanged(store, tmp_path, case):
    name, breaker, message = _bad_video_cases(tmp_path)[case]
    task = make_jigsaws(tmp_path / "d", {"Suturing_B001": 20, "Suturing_C001": 12})
    breaker(task)
    summary = ingest_path(store, task.parent)
    assert list(summary.failed) == ["Suturing_B001"], (name, summary.failed, summary.warnings)
    import re
    assert re.search(message, summary.failed["Suturing_B001"]), (name, summary.failed)
    assert summary.added == ["Suturing_C001"]
    names = store.read(lambda s: list(s.scalars(select(Video.name))))
    assert names == ["Suturing_C001"]
    frames_c = store.read(lambda s: s.scalar(select(func.count()).select_from(Frame)))
    assert frames_c == 6


def test_parsers_name_line_and_fix():
    with pytest.raises(InputError, match=r"k.txt:2: expected 76"):
        parse_kinematics_text(kinematics_text(1) + "1 2 3\n", source="k.txt")
    with pytest.raises(InputError, match="empty"):
        parse_kinematics_text("\n\n", source="k.txt")
    rows, errors = parse_meta_text(
        "Suturing_B001\t\tI\t\t20\t\t3\t\t3\t\t3\t\t3\t\t4\t\t4\n\nSuturing_C001\tE\t9\t1\t1\t1\t1\t1\t9\n")
    assert rows["Suturing_B001"].skill_level == "I" and rows["Suturing_B001"].grs_total == 20
    assert len(errors) == 1 and "1..5" in errors[0] and ":3:" in errors[0]


def test_plain_folder_and_missing_path(store, tmp_path):
    write_video(tmp_path / "plain" / "case one.avi", 8)
    summary = ingest_path(store, tmp_path / "plain")
    assert summary.added == ["case one"]
    v = store.read(lambda s: get_video(s, "case one"))
    assert v.skill_level is None and v.kinematics_rows is None and v.frame_count == 4
    with pytest.raises(InputError, match="does not exist"):
        ingest_path(store, tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no videos found"):
        ingest_path(store, tmp_path / "empty")


def test_huge_frames_are_refused_before_decoding(store, tmp_path):
    write_video(tmp_path / "big" / "huge.avi", 1, size_wh=(4200, 4100))
    write_video(tmp_path / "big" / "fine.avi", 4)
    summary = ingest_path(store, tmp_path / "big")
    assert "exceed the" in summary.failed["huge"] and "downscale first" in summary.failed["huge"]
    assert summary.added == ["fine"]


def test_unicode_and_very_long_names_round_trip(store, tmp_path):
    long_name = "Nähte_日本_" + "x" * 220
    write_video(tmp_path / "names" / f"{long_name}.avi", 4)
    write_video(tmp_path / "names" / "résumé case.avi", 6)
    summary = ingest_path(store, tmp_path / "names")
    assert summary.ok and sorted(summary.added) == sorted([long_name, "résumé case"])
    assert store.read(lambda s: get_video(s, long_name)).frame_count == 2
