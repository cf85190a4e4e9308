"""The threaded ingest pipeline stores exactly what a plain sequential decode gives, in order."""

from __future__ import annotations

import hashlib
import shutil

import cv2
import pytest
from sqlalchemy import select

from labeltool.images import bgr_to_jpeg
from labeltool.ingest import IngestOptions, ingest_path
from labeltool.ingest.pipeline import ENCODE_AHEAD
from labeltool.store.models import Frame, FrameImage, Video
from tests.ingest.builders import make_jigsaws


def _sequential(path, size_wh, step):
    """``(source_index, jpeg)`` of every ``step``-th frame: one thread, one frame at a time."""
    cap = cv2.VideoCapture(str(path))
    out, src = [], 0
    while True:
        ok, bgr = cap.read()
        if not ok:
            break
        if src % step == 0:
            if size_wh is not None and (bgr.shape[1], bgr.shape[0]) != size_wh:
                bgr = cv2.resize(bgr, size_wh, interpolation=cv2.INTER_AREA)
            out.append((src, bgr_to_jpeg(bgr)))
        src += 1
    cap.release()
    return out


def _stored(store, name):
    """``(index, source_index, jpeg)`` of the video's stored frames, by index, and its hash."""
    def read(s):
        video = s.scalar(select(Video).where(Video.name == name))
        rows = s.execute(
            select(Frame.index, Frame.source_index, FrameImage.jpeg)
            .join(FrameImage, FrameImage.frame_id == Frame.id)
            .where(Frame.video_id == video.id).order_by(Frame.index))
        return [tuple(r) for r in rows], video.content_hash
    return store.read(read)


@pytest.mark.parametrize("options, size_wh, step", [
    (IngestOptions(), (640, 480), 2),                       # the default: resized, every second frame
    (IngestOptions(size_wh=None, fps=None), None, 1),       # native size and rate: every frame as decoded
])
def test_threaded_pipeline_stores_the_sequential_frames_in_order(store, tmp_path, options, size_wh, step):
    # More frames than the encoder runs ahead, so frames finish out of step with decoding.
    n = 6 * ENCODE_AHEAD + 3
    root = make_jigsaws(tmp_path / "d", {"Suturing_B001": n, "Suturing_C001": n - 7, "Suturing_D001": 5})
    summary = ingest_path(store, root, options)
    assert summary.ok and sorted(summary.added) == ["Suturing_B001", "Suturing_C001", "Suturing_D001"]
    for name in summary.added:
        path = root / "video" / f"{name}_capture1.avi"
        expected = _sequential(path, size_wh, step)
        rows, content_hash = _stored(store, name)
        assert [(i, src) for i, src, _ in rows] == [(i, src) for i, (src, _) in enumerate(expected)]
        assert all(jpeg == want for (_, _, jpeg), (_, want) in zip(rows, expected, strict=True)), name
        assert content_hash == hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_copy_in_the_same_folder_is_skipped_while_the_first_is_written(store, tmp_path):
    root = make_jigsaws(tmp_path / "d", {"Suturing_B001": 30, "Suturing_C001": 12})
    video = root / "video"
    shutil.copyfile(video / "Suturing_B001_capture1.avi", video / "Suturing_B002_capture1.avi")  # checked while B001 is written
    summary = ingest_path(store, root)
    assert summary.ok, summary.lines()
    assert sorted(summary.added) == ["Suturing_B001", "Suturing_C001"] and summary.skipped == ["Suturing_B002"]


def test_a_failed_video_between_good_ones_leaves_the_others_written(store, tmp_path):
    root = make_jigsaws(tmp_path / "d", {"Suturing_B001": 20, "Suturing_C001": 20, "Suturing_D001": 20})
    (root / "kinematics" / "AllGestures" / "Suturing_C001.txt").write_text("1 2 3\n")
    summary = ingest_path(store, root)
    assert sorted(summary.added) == ["Suturing_B001", "Suturing_D001"]
    assert list(summary.failed) == ["Suturing_C001"] and "76 kinematic columns" in summary.failed["Suturing_C001"]
    assert store.read(lambda s: sorted(s.scalars(select(Video.name)))) == ["Suturing_B001", "Suturing_D001"]
