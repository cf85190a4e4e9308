"""Small hand-built JIGSAWS folders: real MJPG videos written by OpenCV, text side files."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def write_video(path: Path, n_frames: int, size_wh=(320, 240), fps=30.0) -> None:
    """An MJPG video whose pixels depend on the file name (so each file hashes differently)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size_wh)
    assert writer.isOpened()
    w, h = size_wh
    for i in range(n_frames):
        img = np.full((h, w, 3), 90, np.uint8)
        cv2.rectangle(img, (5 + i * 3 % (w - 40), 20), (35 + i * 3 % (w - 40), 60), (200, 200, 200), -1)
        cv2.putText(img, f"{path.stem[:12]} {i}", (5, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2)
        writer.write(img)
    writer.release()


def kinematics_text(n_rows: int, n_cols: int = 76) -> str:
    """Row r, column c (1-based) holds r + c / 1000, so alignment is checkable."""
    return "\n".join(
        "  ".join(f"{r + c / 1000:.6e}" for c in range(1, n_cols + 1)) for r in range(n_rows)
    ) + "\n"


def make_jigsaws(root: Path, trials: dict[str, int], *, kin_rows: dict[str, int] | None = None,
                 meta_lines: list[str] | None = None) -> Path:
    """A ``Suturing`` task folder with the given ``trial name -> frame count``."""
    task = root / "Suturing"
    (task / "kinematics" / "AllGestures").mkdir(parents=True, exist_ok=True)
    for name, n in trials.items():
        write_video(task / "video" / f"{name}_capture1.avi", n)
        rows = (kin_rows or {}).get(name, n)
        (task / "kinematics" / "AllGestures" / f"{name}.txt").write_text(kinematics_text(rows))
    if meta_lines is None:
        meta_lines = [f"{name}\t\tN\t\t13\t\t2\t\t2\t\t2\t\t2\t\t3\t\t2" for name in trials]
    (task / "meta_file_Suturing.txt").write_text("\n".join(meta_lines) + "\n")
    return task


