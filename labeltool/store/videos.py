"""Videos, frames, frame images and kinematics: inserts and fast reads."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import func, insert, select
from sqlalchemy.orm import Session, joinedload

from labeltool.images import bytes_to_rgb
from labeltool.store.db import StoreError
from labeltool.store.models import Frame, FrameImage, Kinematics, Label, Video

PSM_LEFT, PSM_RIGHT = 38, 57  # 0-based first column of each PSM group (JIGSAWS 39 / 58)
INSERT_CHUNK = 256  # frames per multi-row insert (bounded statement size with JPEG blobs)


@dataclass
class NewFrame:
    """One decoded frame ready to store: indices, time and the encoded JPEG."""

    index: int
    source_index: int
    timestamp_s: float
    jpeg: bytes
    kinematics_row: int | None = None


@dataclass
class NewVideo:
    """Everything ingest learned about a video, inserted in one transaction."""

    name: str
    source_path: str
    content_hash: str
    native_fps: float
    stored_fps: float
    native_size_wh: tuple[int, int]
    size_wh: tuple[int, int]
    native_frame_count: int
    frames: list[NewFrame]
    task: str | None = None
    trial: str | None = None
    surgeon: str | None = None
    skill_level: str | None = None
    grs_total: float | None = None
    grs_scores: list[int] | None = None
    kinematics: np.ndarray | None = None  # (rows, 76) float64
    kinematics_note: str | None = None
    camera: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def kinematics_row_values(frame_id: int, source_row: int, values: np.ndarray) -> dict[str, Any]:
    """The ``kinematics`` row of one stored frame, as column values."""
    v = [float(x) for x in values]
    left, right = v[PSM_LEFT:PSM_LEFT + 19], v[PSM_RIGHT:PSM_RIGHT + 19]
    return {
        "frame_id": frame_id, "source_row": source_row,
        "psm_left_x": left[0], "psm_left_y": left[1], "psm_left_z": left[2],
        "psm_left_rot": left[3:12], "psm_left_gripper": left[18],
        "psm_right_x": right[0], "psm_right_y": right[1], "psm_right_z": right[2],
        "psm_right_rot": right[3:12], "psm_right_gripper": right[18],
        "values": v,
    }


def video_by_hash(session: Session, content_hash: str) -> Video | None:
    return session.scalar(select(Video).where(Video.content_hash == content_hash))


def video_by_name(session: Session, name: str) -> Video | None:
    return session.scalar(select(Video).where(Video.name == name))


def insert_video(session: Session, new: NewVideo) -> Video:
    """Insert a video with all its frames, images and kinematics (caller owns the transaction)."""
    if video_by_name(session, new.name) is not None:
        raise StoreError(
            f"a different video named {new.name} is already in the store; "
            "rename the file or remove the old video first"
        )
    video = Video(
        name=new.name, source_path=new.source_path, content_hash=new.content_hash,
        task=new.task, trial=new.trial, surgeon=new.surgeon, skill_level=new.skill_level,
        grs_total=new.grs_total, grs_scores=new.grs_scores,
        native_fps=new.native_fps, stored_fps=new.stored_fps,
        native_width=new.native_size_wh[0], native_height=new.native_size_wh[1],
        width=new.size_wh[0], height=new.size_wh[1],
        native_frame_count=new.native_frame_count, frame_count=len(new.frames),
        kinematics_rows=None if new.kinematics is None else int(new.kinematics.shape[0]),
        kinematics_note=new.kinematics_note, camera=new.camera,
    )
    session.add(video)
    session.flush()
    # Multi-row inserts (a few statements per video, not one per row); ids come back in order.
    frame_ids: list[int] = []
    for start in range(0, len(new.frames), INSERT_CHUNK):
        chunk = new.frames[start:start + INSERT_CHUNK]
        frame_ids += session.scalars(
            insert(Frame).returning(Frame.id, sort_by_parameter_order=True),
            [{"video_id": video.id, "index": f.index, "source_index": f.source_index, "timestamp_s": f.timestamp_s}
             for f in chunk],
        ).all()
        ids = frame_ids[start:]
        session.execute(insert(FrameImage), [{"frame_id": fid, "jpeg": f.jpeg} for fid, f in zip(ids, chunk)])
        if new.kinematics is not None:
            rows = [kinematics_row_values(fid, f.kinematics_row, new.kinematics[f.kinematics_row])
                    for fid, f in zip(ids, chunk) if f.kinematics_row is not None]
            if rows:
                session.execute(insert(Kinematics), rows)
    session.flush()
    return video


def list_videos(session: Session) -> list[Video]:
    return list(session.scalars(select(Video).order_by(Video.name)))


def get_video(session: Session, video: int | str) -> Video:
    row = session.get(Video, video) if isinstance(video, int) else video_by_name(session, video)
    if row is None:
        raise StoreError(f"no video {video!r} in the store; see `labeltool status` for names")
    return row


def get_frame(session: Session, video_id: int, index: int) -> Frame:
    frame = session.scalar(select(Frame).where(Frame.video_id == video_id, Frame.index == index))
    if frame is None:
        video = session.get(Video, video_id)
        count = video.frame_count if video else 0
        raise StoreError(f"frame {index} does not exist (the video has frames 0..{count - 1})")
    return frame


def frame_with_video(session: Session, video_id: int, index: int) -> Frame:
    """:func:`get_frame` with its video loaded in the same query."""
    frame = session.scalar(
        select(Frame).options(joinedload(Frame.video)).where(Frame.video_id == video_id, Frame.index == index)
    )
    return frame if frame is not None else get_frame(session, video_id, index)  # raises the clear error


def frame_ids_at(session: Session, video_id: int, indices: Sequence[int]) -> list[int]:
    """Ids of the video's frames at these stored indices (those that exist)."""
    return [int(f) for f in session.scalars(
        select(Frame.id).where(Frame.video_id == video_id, Frame.index.in_(list(indices))))]


def frames_between(session: Session, video_id: int, first: int, last: int) -> list[Frame]:
    """The video's frames with ``first <= index <= last``, in order."""
    return list(session.scalars(
        select(Frame).where(Frame.video_id == video_id, Frame.index >= first, Frame.index <= last)
        .order_by(Frame.index)))


def frame_rows(session: Session, video_id: int) -> list[tuple[int, int, int]]:
    """``(frame_id, index, source_index)`` of every frame of the video, in order (no pixels)."""
    rows = session.execute(
        select(Frame.id, Frame.index, Frame.source_index).where(Frame.video_id == video_id).order_by(Frame.index))
    return [(int(a), int(b), int(c)) for a, b, c in rows]


def frame_jpeg(session: Session, frame_id: int) -> bytes:
    jpeg = session.scalar(select(FrameImage.jpeg).where(FrameImage.frame_id == frame_id))
    if jpeg is None:
        raise StoreError(f"frame {frame_id} has no stored image")
    return jpeg


def frame_jpegs(session: Session, frame_ids: list[int]) -> dict[int, bytes]:
    """``frame_id -> JPEG bytes`` of the stored frame images (one query)."""
    rows = session.execute(select(FrameImage.frame_id, FrameImage.jpeg).where(FrameImage.frame_id.in_(list(frame_ids))))
    return {int(fid): jpeg for fid, jpeg in rows}


def frame_jpegs_at(session: Session, video_id: int, indices: Sequence[int]) -> list[tuple[int, bytes]]:
    """``(stored index, JPEG bytes)`` of a video's frames at ``indices``, in index order (one query)."""
    rows = session.execute(
        select(Frame.index, FrameImage.jpeg).join(FrameImage, FrameImage.frame_id == Frame.id)
        .where(Frame.video_id == video_id, Frame.index.in_(list(indices))).order_by(Frame.index))
    return [(int(index), jpeg) for index, jpeg in rows]


def decode_jpeg_rgb(jpeg: bytes) -> np.ndarray:
    """JPEG bytes → ``(H, W, 3)`` uint8 RGB."""
    rgb = bytes_to_rgb(jpeg)
    if rgb is None:
        raise StoreError("stored frame image is not a readable JPEG")
    return rgb


def frame_rgb(session: Session, frame_id: int) -> np.ndarray:
    return decode_jpeg_rgb(frame_jpeg(session, frame_id))


def kinematics_for_video(session: Session, video_id: int) -> tuple[np.ndarray, np.ndarray]:
    """``(frame_indices (N,), psm_xyz (N, 2, 3))`` for frames with a kinematics row."""
    rows = session.execute(  # the six columns only: the JSON of all 76 values stays unread
        select(Frame.index, Kinematics.psm_left_x, Kinematics.psm_left_y, Kinematics.psm_left_z,
               Kinematics.psm_right_x, Kinematics.psm_right_y, Kinematics.psm_right_z)
        .join(Kinematics, Kinematics.frame_id == Frame.id)
        .where(Frame.video_id == video_id)
        .order_by(Frame.index)
    ).all()
    idx = np.array([r[0] for r in rows], dtype=np.int64)
    xyz = np.array([r[1:] for r in rows], dtype=np.float64).reshape(-1, 2, 3)
    return idx, xyz


def status_summary(session: Session) -> dict[str, Any]:
    """Counts for ``labeltool status``: videos, frames and labels per status (one grouped query)."""
    per_video: dict[int, dict[str, int]] = {}
    for vid, status, count in session.execute(
        select(Frame.video_id, Label.status, func.count())
        .join(Frame, Frame.id == Label.frame_id)
        .where(Label.lane == 0)
        .group_by(Frame.video_id, Label.status)
    ):
        per_video.setdefault(int(vid), {})[status] = int(count)
    per_status: dict[str, int] = {}
    for counts in per_video.values():
        for status, count in counts.items():
            per_status[status] = per_status.get(status, 0) + count
    videos = [
        {
            "name": v.name, "frames": v.frame_count, "skill": v.skill_level,
            "surgeon": v.surgeon, "split": v.split,
            "labels": dict(sorted(per_video.get(v.id, {}).items())),  # the same JSON on every engine
            "fps": v.stored_fps, "size_wh": [v.width, v.height],
        }
        for v in list_videos(session)
    ]
    return {
        "videos": len(videos),
        "frames": int(session.scalar(select(func.count()).select_from(Frame)) or 0),
        "labels": dict(sorted(per_status.items())),
        "per_video": videos,
    }
