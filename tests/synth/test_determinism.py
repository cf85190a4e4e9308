"""Same seed, same bytes; another seed, another dataset; a trial ignores its siblings."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from labeltool.synth import generate_dataset

from .conftest import DURATION_S, SEED


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return np.stack(frames)


def test_same_seed_gives_identical_files_whatever_the_number_of_videos(small_dataset, tmp_path):
    assert generate_dataset(tmp_path, n_videos=1, seed=SEED, duration_s=DURATION_S) == ["Suturing_B001"]
    for rel in ("Suturing/kinematics/AllGestures/Suturing_B001.txt",
                "ground_truth/Suturing_B001/arrays.npz", "ground_truth/Suturing_B001/ground_truth.json"):
        assert (tmp_path / rel).read_bytes() == (small_dataset / rel).read_bytes(), rel
    meta = (tmp_path / "Suturing/meta_file_Suturing.txt").read_text()
    assert meta == (small_dataset / "Suturing/meta_file_Suturing.txt").read_text().splitlines(True)[0]
    video = "Suturing/video/Suturing_B001_capture1.avi"
    assert np.array_equal(_frames(tmp_path / video), _frames(small_dataset / video))


def test_another_seed_gives_another_dataset(small_dataset, tmp_path):
    generate_dataset(tmp_path, n_videos=1, seed=SEED + 1, duration_s=0.5)
    kin = "Suturing/kinematics/AllGestures/Suturing_B001.txt"
    ours = np.loadtxt(tmp_path / kin)
    theirs = np.loadtxt(small_dataset / kin)[: len(ours)]
    assert not np.allclose(ours, theirs)
    video = "Suturing/video/Suturing_B001_capture1.avi"
    assert not np.array_equal(_frames(tmp_path / video)[0], _frames(small_dataset / video)[0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_videos": 0}, "n_videos must be in 1..40"),
        ({"n_videos": 41}, "n_videos must be in 1..40"),
        ({"duration_s": 0.0}, "at least one frame"),
        ({"task": "Sut-uring"}, "task must be letters"),
        ({"fps": 0.0}, "fps must be positive"),
    ],
)
def test_bad_arguments_are_rejected_before_any_work(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_dataset(tmp_path, **kwargs)
    assert not any(tmp_path.iterdir())


def test_trials_spread_over_surgeons_first(tmp_path):
    from labeltool.synth.dataset import trial_slots

    slots = trial_slots(10)
    assert slots[:8] == [(s, 1) for s in "BCDEFGHI"]
    assert slots[8:] == [("B", 2), ("C", 2)]


def test_a_failing_worker_process_reports_its_error(tmp_path):
    from labeltool.synth.workers import run_in_subprocesses

    job = {"out_dir": str(tmp_path), "task": "Suturing", "surgeon": "Z", "number": 1, "index": 0, "seed": 0,
           "n_frames": 1, "fps": 30.0, "size_wh": [64, 48]}
    with pytest.raises(RuntimeError, match="unknown surgeon 'Z'"):
        run_in_subprocesses([job], n_workers=1)


def test_workers_and_in_process_rendering_agree(small_dataset, tmp_path):
    generate_dataset(tmp_path, n_videos=2, seed=SEED, duration_s=0.2, workers=2)
    serial = tmp_path / "serial"
    generate_dataset(serial, n_videos=2, seed=SEED, duration_s=0.2, workers=1)
    for rel in ("Suturing/meta_file_Suturing.txt", "ground_truth/Suturing_C001/arrays.npz",
                "Suturing/kinematics/AllGestures/Suturing_B001.txt"):
        assert (tmp_path / rel).read_bytes() == (serial / rel).read_bytes(), rel
