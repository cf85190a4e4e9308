"""The learn package's reads of the store: curated training frames and their label snapshot.

A frame is **curated** when both tools' lane-0 labels are finished by a person and carry a
usable answer: accepted, or absent (:data:`TRAINING_STATUSES`, the project's "exportable"
set). Proposals are never training targets (a model trained on its own output learns
nothing); ``corrected`` may be half-way through an edit (it is saved on every stroke) until
the resident accepts it; a rejected label says the mask is wrong without giving the right
one, so its frame is left out.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from labeltool.record import TOOLS, LabelRecord, LabelStatus
from labeltool.store.labels import record_from_row
from labeltool.store.models import Frame, FrameImage, Label, Revision, Video
from labeltool.store.videos import decode_jpeg_rgb, get_video

TRAINING_STATUSES = tuple(sorted(LabelStatus.EXPORTABLE, key=lambda s: s.value))  # accepted, absent


@dataclass(frozen=True)
class CuratedFrame:
    """A frame whose two tools are human-finished (lane 0)."""

    frame_id: int
    video: str
    frame_index: int
    labels: dict[str, LabelRecord]  # tool -> curated label


@dataclass(frozen=True)
class VideoFacts:
    id: int
    name: str
    size_wh: tuple[int, int]
    frame_count: int
    split: str | None


def videos_facts(session: Session, names: list[str] | None = None, split: str | None = None) -> list[VideoFacts]:
    """The store's videos (or the named ones, or one split's), by name."""
    rows = [get_video(session, n) for n in names] if names else list(session.scalars(select(Video).order_by(Video.name)))
    if split is not None:
        rows = [v for v in rows if v.split == split]
    return [VideoFacts(v.id, v.name, (v.width, v.height), v.frame_count, v.split) for v in rows]


def curated_frames(session: Session, video_ids: list[int] | None = None) -> list[CuratedFrame]:
    """Every curated frame (both tools in :data:`TRAINING_STATUSES`), by video and index."""
    wanted = [s.value for s in TRAINING_STATUSES]
    q = (select(Label, Frame.index, Video.name).join(Frame, Frame.id == Label.frame_id)
         .join(Video, Video.id == Frame.video_id)
         .where(Label.lane == 0, Label.status.in_(wanted)).order_by(Video.name, Frame.index, Label.tool))
    if video_ids is not None:
        q = q.where(Frame.video_id.in_(video_ids))
    per_frame: dict[int, tuple[str, int, dict[str, LabelRecord]]] = {}
    for row, index, name in session.execute(q):
        per_frame.setdefault(row.frame_id, (name, int(index), {}))[2][row.tool] = record_from_row(row)
    return [CuratedFrame(fid, name, idx, labels) for fid, (name, idx, labels) in per_frame.items()
            if len(labels) == len(TOOLS)]


def status_counts(session: Session, video_ids: list[int] | None = None) -> dict[str, int]:
    """Lane-0 labels per status (for the "not enough curated labels" message)."""
    q = select(Label.status, func.count()).join(Frame, Frame.id == Label.frame_id).where(Label.lane == 0)
    if video_ids is not None:
        q = q.where(Frame.video_id.in_(video_ids))
    return {k: int(v) for k, v in session.execute(q.group_by(Label.status).order_by(Label.status))}


def snapshot(frames: list[CuratedFrame], session: Session) -> dict:
    """What a model was trained on: counts, videos and a hash of the label versions used."""
    keys = sorted(f"{r.label_id}:{r.version}" for f in frames for r in f.labels.values())
    return {
        "frames": len(frames),
        "labels": len(keys),
        "videos": sorted({f.video for f in frames}),
        "labels_sha256": hashlib.sha256("\n".join(keys).encode()).hexdigest(),
        "max_revision_id": session.scalar(select(func.max(Revision.id))),
    }


def frame_images(session: Session, frame_ids: list[int]) -> dict[int, np.ndarray]:
    """Decoded RGB of the given frames."""
    out: dict[int, np.ndarray] = {}
    for start in range(0, len(frame_ids), 32):
        chunk = frame_ids[start:start + 32]
        for fid, jpeg in session.execute(select(FrameImage.frame_id, FrameImage.jpeg).where(FrameImage.frame_id.in_(chunk))):
            out[int(fid)] = decode_jpeg_rgb(jpeg)
    return out


def frame_ids_at(session: Session, video_id: int, indices: list[int]) -> dict[int, int]:
    """``{index: frame_id}`` of a video's frames at the given stored indices."""
    rows = session.execute(select(Frame.index, Frame.id).where(Frame.video_id == video_id, Frame.index.in_(indices)))
    return {int(i): int(f) for i, f in rows}
