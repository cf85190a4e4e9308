"""Per-video inputs of an evaluation: frames, kinematics (the world ground truth), the
ground-truth visibility and camera depth when a synthetic dataset is given, intrinsics.

Rules:

- ground-truth world tips are the PSM-L / PSM-R xyz kinematics of each stored frame
  (``kinematics_for_video``); a frame without a kinematics row has no ground truth and is
  never scored;
- ground-truth visibility: a tip with a kinematics row is visible, unless ``--gt-dir`` is
  given and the synthetic ground truth says it is hidden or outside the frame;
- intrinsics (stored-frame pixels), first found: ``--intrinsics fx,fy,cx,cy``, then
  ``Video.camera`` (``fx, fy, cx, cy`` in native pixels unless it has ``size_wh``), then the
  ground-truth camera from ``--gt-dir`` scaled to the stored size.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from labeltool.store import Store
from labeltool.store.videos import frame_rows, kinematics_for_video, list_videos

if TYPE_CHECKING:
    from labeltool.store.models import Video
from labeltool.track3d.camera import Intrinsics, intrinsics_from_video_json, parse_intrinsics
from labeltool.track3d.errors import EvaluationError


@dataclass
class VideoData:
    """One video, arrays over its stored frames ``T`` and tools (0 left, 1 right)."""

    video_id: int
    name: str
    split: str | None
    size_wh: tuple[int, int]
    frame_id: np.ndarray        # (T,) int
    index: np.ndarray           # (T,) stored frame index
    source_index: np.ndarray    # (T,) native frame index
    has_kin: np.ndarray         # (T,) bool
    gt_world: np.ndarray        # (T, 2, 3) metres, nan without kinematics
    gt_visible: np.ndarray      # (T, 2) bool
    gt_cam_z: np.ndarray | None = None          # (T, 2) metres, synthetic only
    camera_centre_world: np.ndarray | None = None  # (3,), synthetic only
    intrinsics: Intrinsics | None = None

    @property
    def n_frames(self) -> int:
        return int(self.frame_id.size)


def _select_videos(store: Store, names: list[str] | None, split: str | None) -> list[Video]:
    videos = store.read(list_videos)
    if not videos:
        raise EvaluationError("the store has no videos; ingest some first (labeltool ingest PATH)")
    if names:
        known = {v.name: v for v in videos}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise EvaluationError(
                f"no video named {', '.join(unknown)} in the store; see `labeltool status` for names"
            )
        videos = [known[n] for n in names]
    if split:
        videos = [v for v in videos if v.split == split]
        if not videos:
            raise EvaluationError(f"no video has split {split!r}; assign splits first or drop --split")
    return videos


def load_videos(
    store: Store,
    *,
    names: list[str] | None = None,
    split: str | None = None,
    gt=None,  # labeltool.track3d.depth.gt.GroundTruthSet | None
    intrinsics_text: str | None = None,
) -> list[VideoData]:
    """Everything the evaluation needs about each selected video (no pixels)."""
    out: list[VideoData] = []
    no_kin: list[str] = []
    for video in _select_videos(store, names, split):
        rows = store.read(lambda s, vid=video.id: frame_rows(s, vid))
        kin_idx, kin_xyz = store.read(lambda s, vid=video.id: kinematics_for_video(s, vid))
        if kin_idx.size == 0:
            no_kin.append(video.name)
            continue
        frame_id = np.array([r[0] for r in rows], dtype=np.int64)
        index = np.array([r[1] for r in rows], dtype=np.int64)
        source_index = np.array([r[2] for r in rows], dtype=np.int64)
        pos = {int(i): k for k, i in enumerate(index)}
        gt_world = np.full((index.size, 2, 3), np.nan)
        has_kin = np.zeros(index.size, bool)
        for i, xyz in zip(kin_idx, kin_xyz):
            gt_world[pos[int(i)]] = xyz
            has_kin[pos[int(i)]] = True
        size_wh = (int(video.width), int(video.height))
        data = VideoData(
            video_id=video.id, name=video.name, split=video.split, size_wh=size_wh,
            frame_id=frame_id, index=index, source_index=source_index, has_kin=has_kin,
            gt_world=gt_world, gt_visible=np.repeat(has_kin[:, None], 2, axis=1),
        )
        if intrinsics_text:
            data.intrinsics = parse_intrinsics(intrinsics_text, size_wh)
        else:
            data.intrinsics = intrinsics_from_video_json(
                video.camera, native_size_wh=(int(video.native_width), int(video.native_height)), size_wh=size_wh
            )
        if gt is not None:
            _add_ground_truth(data, gt.get(video.name))
        out.append(data)
    if no_kin:
        raise EvaluationError(
            f"{', '.join(no_kin)} {'has' if len(no_kin) == 1 else 'have'} no kinematics, so there is no "
            "ground truth to score against; ingest with the kinematics files "
            "(kinematics/AllGestures/<video>.txt) or leave those videos out with --videos"
        )
    return out


def _add_ground_truth(data: VideoData, truth) -> None:  # labeltool.synth.GroundTruth
    src = data.source_index
    if src.max(initial=0) >= truth.n_frames:
        raise EvaluationError(
            f"{data.name}: stored frames reach native frame {int(src.max())} but the ground truth in "
            f"--gt-dir has {truth.n_frames}; pass the dataset this store was ingested from"
        )
    data.gt_visible = data.has_kin[:, None] & truth.visible[src]
    data.gt_cam_z = truth.tip_cam_xyz[src, :, 2].astype(np.float64)
    data.camera_centre_world = np.asarray(truth.camera.t_world_from_cam, dtype=np.float64)
    if data.intrinsics is None:
        cam = truth.camera.scaled(data.size_wh)
        data.intrinsics = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, cam.size_wh, source="--gt-dir camera")


def gt_tips_for(data: VideoData, truth) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth tips in stored-frame pixels ``(T, 2, 2)`` and visibility ``(T, 2)``."""
    src = data.source_index
    uv = truth.tip_xy[src].astype(np.float64)
    nw, nh = truth.size_wh
    w, h = data.size_wh
    if (nw, nh) != (w, h):
        uv = (uv + 0.5) * np.array([w / nw, h / nh]) - 0.5
    return uv, truth.visible[src].astype(bool)
