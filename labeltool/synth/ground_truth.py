"""Ground-truth sidecar of a synthetic trial: what only tests and evaluation may read.

Layout: ``<dataset>/ground_truth/<Task>_<Trial>/`` holds

- ``ground_truth.json``: trial facts, the camera (intrinsics and robot-from-camera pose),
  the pad plane and the tool ports, format version;
- ``arrays.npz`` (compressed): ``tip_xy (T, 2, 2)`` px, ``tip_cam_xyz`` and
  ``tip_world_xyz (T, 2, 3)`` m, ``visible``/``present (T, 2)`` bool, ``grip_rad (T, 2)``,
  ``rot_world (T, 2, 3, 3)``, ``capsules_cam (T, 2, P, 7)`` (per part
  ``[a_xyz, b_xyz, radius]`` in the camera frame, the exact tool geometry; parts are
  ``scene.PART_NAMES``), ``needle_holder (T,)`` int8
  (-1 none, 0 left, 1 right) and ``masks_packed (T, 2, H, ceil(W / 8))`` uint8 (tool
  masks packed with ``np.packbits`` along the row).

Depth is not stored per pixel: :meth:`GroundTruth.depth` recomputes it exactly from the
pad plane and the tool capsules with the same code that rendered the video.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from labeltool.synth.camera import CameraModel, camera_from_json
from labeltool.synth.geometry import plane_ray_depth
from labeltool.synth.render import zbuffer
from labeltool.synth.scene import PART_NAMES

FORMAT_VERSION = 1
GT_DIRNAME = "ground_truth"
_JSON = "ground_truth.json"
_NPZ = "arrays.npz"
_ARRAYS = (
    "tip_xy", "tip_cam_xyz", "tip_world_xyz", "visible", "present", "grip_rad",
    "rot_world", "capsules_cam", "needle_holder", "masks_packed",
)


class GroundTruth:
    """Exact labels of one synthetic video, at its native resolution.

    Attributes:
        trial: e.g. ``"Suturing_B001"``; ``surgeon`` its letter, ``skill`` ``N``/``I``/``E``.
        fps, size_wh, n_frames: native video frame rate, ``(W, H)`` and frame count.
        camera: the :class:`CameraModel` (intrinsics for ``size_wh`` and robot-from-camera pose).
        tip_xy: ``(T, 2, 2)`` float pixel ``(u, v)`` of each tip; tool axis 0 = left, 1 = right.
        tip_cam_xyz: ``(T, 2, 3)`` metres, camera frame (``z`` = depth along the optical axis).
        tip_world_xyz: ``(T, 2, 3)`` metres, robot frame; equals the PSM xyz kinematics rows.
        visible: ``(T, 2)`` bool, tip inside the frame and not hidden by the other tool or the pad.
        present: ``(T, 2)`` bool, at least one pixel of the tool is visible.
        grip_rad: ``(T, 2)`` jaw opening; ``rot_world`` ``(T, 2, 3, 3)`` tool rotation (robot frame).
        capsules_cam: ``(T, 2, P, 7)`` tool geometry (camera frame); ``needle_holder`` ``(T,)`` int8.
        n_kinematic_rows: rows in the trial's kinematics file (may differ from ``n_frames``
            by 1-3, as in the real data); ``task``: e.g. ``"Suturing"``.
        pad_normal_xyz, pad_offset_m: the pad plane ``normal . X = offset`` (camera frame).
        scene: the look preset (``jigsaws``, ``tissue``, ``boxtrainer``, ``pad``); the drawn
            appearance choices are in ``meta["look"]``; jaw_length_m: per tool.
        meta: the sidecar's JSON as a dict.
    """

    def __init__(self, meta: dict, arrays: dict[str, np.ndarray]) -> None:
        self.meta = meta
        self.trial: str = meta["trial"]
        self.task: str = meta["task"]
        self.surgeon: str = meta["surgeon"]
        self.skill: str = meta["skill"]
        self.fps: float = float(meta["fps"])
        self.size_wh: tuple[int, int] = (int(meta["size_wh"][0]), int(meta["size_wh"][1]))
        self.n_frames: int = int(meta["n_frames"])
        self.n_kinematic_rows: int = int(meta["n_kinematic_rows"])
        self.camera: CameraModel = camera_from_json(meta["camera"])
        self.scene: str = meta.get("scene", "pad")  # the preset (sidecars older than presets: the pad look)
        self.jaw_length_m: tuple[float, float] = tuple(
            float(t["jaw_length_m"]) for t in meta.get("tool_shapes", [{"jaw_length_m": 0.01}] * 2))
        self.pad_normal_xyz = np.asarray(meta["pad"]["normal_xyz"], dtype=np.float64)
        self.pad_offset_m = float(meta["pad"]["offset_m"])
        missing = [k for k in _ARRAYS if k not in arrays]
        if missing:
            raise ValueError(f"ground truth of {self.trial} lacks arrays {missing}; regenerate the dataset")
        t = self.n_frames
        w, h = self.size_wh
        expected = {
            "tip_xy": (t, 2, 2), "tip_cam_xyz": (t, 2, 3), "tip_world_xyz": (t, 2, 3), "visible": (t, 2),
            "present": (t, 2), "grip_rad": (t, 2), "rot_world": (t, 2, 3, 3),
            "capsules_cam": (t, 2, len(PART_NAMES), 7), "needle_holder": (t,),
            "masks_packed": (t, 2, h, (w + 7) // 8),
        }
        for key, shape in expected.items():
            if arrays[key].shape != shape:
                raise ValueError(f"{self.trial}: {key} should have shape {shape}, got {arrays[key].shape}")
        self.tip_xy: np.ndarray = arrays["tip_xy"]
        self.tip_cam_xyz: np.ndarray = arrays["tip_cam_xyz"]
        self.tip_world_xyz: np.ndarray = arrays["tip_world_xyz"]
        self.visible: np.ndarray = arrays["visible"].astype(bool)
        self.present: np.ndarray = arrays["present"].astype(bool)
        self.grip_rad: np.ndarray = arrays["grip_rad"]
        self.rot_world: np.ndarray = arrays["rot_world"]
        self.capsules_cam: np.ndarray = arrays["capsules_cam"]
        self.needle_holder: np.ndarray = arrays["needle_holder"]
        self._masks_packed: np.ndarray = arrays["masks_packed"]
        self._rays: np.ndarray | None = None
        self._pad_depth: np.ndarray | None = None

    def __repr__(self) -> str:
        return (f"GroundTruth(trial={self.trial!r}, skill={self.skill!r}, n_frames={self.n_frames}, "
                f"size_wh={self.size_wh}, fps={self.fps})")

    def _check_frame(self, frame_index: int) -> int:
        i = int(frame_index)
        if not 0 <= i < self.n_frames:
            raise IndexError(f"frame_index {frame_index} out of range for {self.trial} (0..{self.n_frames - 1})")
        return i

    def mask(self, frame_index: int, tool: int) -> np.ndarray:
        """``(H, W)`` bool: visible pixels of ``tool`` (0 left, 1 right) in that frame.

        Shaft, wrist and jaws; not the needle or thread, and not where the other tool, the
        needle or the thread is in front.
        """
        i = self._check_frame(frame_index)
        if tool not in (0, 1):
            raise ValueError(f"tool must be 0 (left) or 1 (right), got {tool!r}")
        w, _ = self.size_wh
        return np.unpackbits(self._masks_packed[i, tool], axis=-1, count=w).astype(bool)

    def label_record(self, frame_index: int, tool: int, *, status=None, **kw):
        """The ground-truth :class:`~labeltool.record.LabelRecord` of ``tool`` (0 left, 1 right)
        at a native frame: its mask and tip (``ACCEPTED`` unless ``status`` is given), or an
        ``ABSENT`` label when the tool is not in the frame. What a resident's correction would
        be, for tests and benchmarks that let the truth stand in for one."""
        from labeltool.record import TOOLS, LabelRecord, LabelStatus

        mask = self.mask(frame_index, tool)
        w, h = self.size_wh
        if not mask.any():
            return LabelRecord.absent(tool=TOOLS[tool], size_hw=(h, w), status=LabelStatus.ABSENT, **kw)
        u, v = (float(c) for c in self.tip_xy[int(frame_index), tool])
        tip = (u, v) if 0 <= u < w and 0 <= v < h else None
        return LabelRecord.from_mask(mask, tool=TOOLS[tool], tip_xy=tip, visible=bool(self.visible[int(frame_index), tool]),
                                     status=LabelStatus.ACCEPTED if status is None else status, **kw)

    def depth(self, frame_index: int) -> np.ndarray:
        """``(H, W)`` float32 metres: camera ``z`` of the nearest pad or tool surface.

        The thin needle and thread are not part of the depth map.
        """
        i = self._check_frame(frame_index)
        if self._rays is None:
            rays = self.camera.pixel_rays()
            # float32 as in rendering, so that the depths match the rendered ones bit for bit
            self._pad_depth = plane_ray_depth(rays, self.pad_normal_xyz, self.pad_offset_m).astype(np.float32)
            self._rays = rays.astype(np.float32)
        zb = zbuffer(self.camera, self._rays, self._pad_depth, self.capsules_cam[i])
        w, h = self.size_wh
        return zb.z.reshape(h, w)


def save_ground_truth(directory: Path, meta: dict, arrays: dict[str, np.ndarray]) -> None:
    """Write one trial's sidecar (byte-identical for identical inputs)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    payload = dict(meta, format_version=FORMAT_VERSION)
    (directory / _JSON).write_text(json.dumps(payload, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    np.savez_compressed(directory / _NPZ, **{k: arrays[k] for k in _ARRAYS})


def load_ground_truth(dataset_dir: Path, trial: str) -> GroundTruth:
    """Load the sidecar of ``trial`` (e.g. ``"Suturing_B001"``) from a generated dataset."""
    directory = Path(dataset_dir) / GT_DIRNAME / trial
    json_path = directory / _JSON
    if not json_path.is_file():
        gt_root = Path(dataset_dir) / GT_DIRNAME
        known = sorted(p.name for p in gt_root.iterdir()) if gt_root.is_dir() else []
        if known:
            hint = f"; trials here: {', '.join(known)}"
        else:
            hint = "; generate a dataset with labeltool.synth.generate_dataset(...)"
        raise FileNotFoundError(f"no ground truth for {trial!r} at {json_path}{hint}")
    meta = json.loads(json_path.read_text(encoding="utf-8"))
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{json_path}: ground-truth format {meta.get('format_version')} is not "
                         f"{FORMAT_VERSION}; regenerate the dataset with this labeltool version")
    with np.load(directory / _NPZ) as data:
        arrays = {k: data[k] for k in data.files}
    return GroundTruth(meta, arrays)
