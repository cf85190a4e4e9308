"""Writers for the JIGSAWS file formats: kinematics text, meta file and MJPG video.

Kinematics: one line per frame, 76 columns: MTM-L 1-19, MTM-R 20-38, PSM-L 39-57,
PSM-R 58-76; each group is xyz (3, metres), rotation matrix (9, row-major), translational
velocity (3, m/s), rotational velocity (3, rad/s), gripper angle (1, rad).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from labeltool.synth.geometry import euler_zyx, rotation_log

KINEMATIC_COLUMNS = 76
MASTER_SCALE = 3.0  # the masters move this much more than the instruments


def round_like_text(values: np.ndarray) -> np.ndarray:
    """Round to what ``%.6e`` text reads back as, so text and arrays agree exactly."""
    flat = np.asarray(values, dtype=np.float64).ravel()
    return np.array([float(f"{v:.6e}") for v in flat]).reshape(np.shape(values))


def _angular_velocity(rot: np.ndarray, fps: float) -> np.ndarray:
    """Spatial angular velocity ``(F, 3)`` rad/s of rotations ``(F, 3, 3)`` by finite differences."""
    f = rot.shape[0]
    if f < 2:
        return np.zeros((f, 3))
    nxt = np.r_[np.arange(1, f), f - 1]
    prv = np.r_[0, np.arange(0, f - 1)]
    steps = (nxt - prv).astype(np.float64)
    rel = rot[nxt] @ np.swapaxes(rot[prv], -1, -2)
    return rotation_log(rel) * (fps / steps)[:, None]


def _group(xyz: np.ndarray, rot: np.ndarray, grip: np.ndarray, fps: float) -> np.ndarray:
    """One 19-column group ``(F, 19)`` for one manipulator."""
    f = xyz.shape[0]
    vel = np.gradient(xyz, 1.0 / fps, axis=0) if f > 1 else np.zeros_like(xyz)
    return np.concatenate([xyz, rot.reshape(f, 9), vel, _angular_velocity(rot, fps), grip[:, None]], axis=1)


def kinematics_table(
    tip_world_xyz: np.ndarray, rot_world: np.ndarray, grip_rad: np.ndarray, fps: float, rng: np.random.Generator
) -> np.ndarray:
    """The ``(F, 76)`` kinematics of both arms, already rounded to the text precision.

    Args:
        tip_world_xyz: ``(F, 2, 3)`` PSM tip positions (left, right), robot frame, metres;
            must already be rounded with :func:`round_like_text` (they are written as is).
        rot_world: ``(F, 2, 3, 3)`` PSM tool rotations in the robot frame.
        grip_rad: ``(F, 2)`` jaw opening angles.
        rng: draws the master-console frame and the master offsets.
    """
    groups = {}
    centre = tip_world_xyz.reshape(-1, 3).mean(axis=0)
    console = euler_zyx(*np.deg2rad(rng.uniform([-100, -20, 160], [-80, 20, 200])))
    for side, name in ((0, "L"), (1, "R")):
        psm_rot = rot_world[:, side]
        groups[f"PSM-{name}"] = _group(tip_world_xyz[:, side], psm_rot, grip_rad[:, side], fps)
        offset = np.array([(-0.12 if side == 0 else 0.12), -0.03, -0.35]) + rng.uniform(-0.01, 0.01, 3)
        mtm_xyz = MASTER_SCALE * (tip_world_xyz[:, side] - centre) @ console.T + offset
        hand = euler_zyx(*np.deg2rad(rng.uniform([-15, -15, -15], [15, 15, 15])))
        mtm_rot = console @ psm_rot @ hand
        mtm_grip = 0.25 + 1.35 * grip_rad[:, side]
        groups[f"MTM-{name}"] = _group(mtm_xyz, mtm_rot, mtm_grip, fps)
    table = np.concatenate([groups[k] for k in ("MTM-L", "MTM-R", "PSM-L", "PSM-R")], axis=1)
    table = round_like_text(table)
    table[:, 38:41] = tip_world_xyz[:, 0]
    table[:, 57:60] = tip_world_xyz[:, 1]
    return table


def kinematics_text(table: np.ndarray) -> str:
    """Fixed-width ``%.6e`` text, one line per row, as in the JIGSAWS release."""
    if table.ndim != 2 or table.shape[1] != KINEMATIC_COLUMNS:
        raise ValueError(f"kinematics table must have shape (F, {KINEMATIC_COLUMNS}), got {table.shape}")
    return "".join("".join(f"{v:>16.6e}" for v in row) + "\n" for row in table)


def meta_line(trial: str, skill: str, grs_items: list[int]) -> str:
    """One meta-file line: trial, skill, GRS total and six items, double-tab separated."""
    if len(grs_items) != 6 or any(not 1 <= s <= 5 for s in grs_items):
        raise ValueError(f"GRS needs six item scores in 1..5, got {grs_items}")
    fields = [trial, skill, str(sum(grs_items))] + [str(s) for s in grs_items]
    return "\t\t".join(fields) + "\n"


class MjpgWriter:
    """OpenCV's built-in MJPG encoder in an AVI container (deterministic, no FFmpeg)."""

    def __init__(self, path: Path, fps: float, size_wh: tuple[int, int], quality: int) -> None:
        self.path = Path(path)
        self.size_wh = tuple(size_wh)
        self._writer = cv2.VideoWriter(
            str(self.path), cv2.CAP_OPENCV_MJPEG, cv2.VideoWriter_fourcc(*"MJPG"), float(fps), self.size_wh
        )
        if not self._writer.isOpened():
            raise OSError(f"could not open {self.path} for writing an MJPG AVI; is the folder writable?")
        self._writer.set(cv2.VIDEOWRITER_PROP_QUALITY, float(quality))

    def write(self, frame_bgr: np.ndarray) -> None:
        """Append one ``(H, W, 3)`` uint8 BGR frame."""
        w, h = self.size_wh
        if frame_bgr.shape != (h, w, 3) or frame_bgr.dtype != np.uint8:
            raise ValueError(f"frame must be ({h}, {w}, 3) uint8 BGR, got {frame_bgr.shape} {frame_bgr.dtype}")
        self._writer.write(frame_bgr)

    def close(self) -> None:
        self._writer.release()

    def __enter__(self) -> MjpgWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
