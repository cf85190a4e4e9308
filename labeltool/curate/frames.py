"""Reading what the correction UI shows: one frame with both tools' labels, fast.

:func:`load_view` checks access and finds the frame in one query
(:func:`labeltool.curate.users.open_frame`), then reads both labels of the user's lane (and, in
a second annotator's lane, the newest proposals, one query) and the frame (through
:class:`FrameCache`, which keeps decoded frames and decodes the next ones in the background).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy.orm import Session

from labeltool.curate import service
from labeltool.curate.users import SessionUser, open_frame
from labeltool.masks import empty_rle
from labeltool.record import NO_SOURCE, TOOLS, LabelRecord, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import labels_of_frame
from labeltool.store.videos import decode_jpeg_rgb, frame_rgb

if TYPE_CHECKING:
    from labeltool.store.models import Frame, Video


@dataclass(frozen=True)
class FrameView:
    """Everything the UI shows for one frame."""

    video_id: int
    video_name: str
    frame_id: int
    frame_index: int
    frame_count: int
    timestamp_s: float
    source_index: int
    lane: int
    meta: dict[str, Any]
    rgb: np.ndarray
    labels: dict[str, LabelRecord]

    @property
    def versions(self) -> dict[str, int]:
        return {t: self.labels[t].version for t in TOOLS}

    @property
    def size_hw(self) -> tuple[int, int]:
        return (int(self.rgb.shape[0]), int(self.rgb.shape[1]))


def video_meta(video: Video) -> dict[str, Any]:
    return {
        "name": video.name, "task": video.task, "trial": video.trial, "surgeon": video.surgeon,
        "skill": video.skill_level, "grs_total": video.grs_total, "split": video.split,
        "fps": video.stored_fps, "native_fps": video.native_fps, "size_wh": [video.width, video.height],
        "frames": video.frame_count,
    }


def _blank(tool: str, frame: Frame, size_hw: tuple[int, int]) -> LabelRecord:
    return LabelRecord(
        tool=tool, rle=empty_rle(size_hw), visible=False, status=LabelStatus.PROPOSED, source=NO_SOURCE,
        version=0, frame_id=frame.id, video_id=frame.video_id, frame_index=frame.index,
    )


def current_record(session: Session, frame: Frame, tool: str, lane: int) -> LabelRecord:
    """The label as the editor should show it (version 0 when nothing is stored yet).

    A second-annotator lane (``lane >= 1``) starts from the newest machine proposal, never
    from another person's correction.
    """
    return current_records(session, frame, lane, tools=(tool,))[tool]


def current_records(session: Session, frame: Frame, lane: int, tools: Sequence[str] = TOOLS) -> dict[str, LabelRecord]:
    """:func:`current_record` for several tools with one query."""
    found = labels_of_frame(session, frame, lane, tools)
    missing = [tool for tool in tools if tool not in found]
    newest = service.newest_proposal_payloads(session, frame.id, missing) if lane > 0 and missing else {}
    out = {}
    for tool in tools:
        if tool in found:
            out[tool] = found[tool]
        elif tool in newest:
            out[tool] = LabelRecord.from_payload(newest[tool], frame_id=frame.id).with_changes(
                version=0, video_id=frame.video_id, frame_index=frame.index)
        else:
            out[tool] = _blank(tool, frame, (frame.video.height, frame.video.width))
    return out


class FrameCache:
    """Decoded frames by id (stored frames never change), with background prefetch."""

    def __init__(self, store: Store, size: int = 48) -> None:
        self.store = store
        self.size = size
        self._items: OrderedDict[int, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()
        self._pool: Any = None

    def get(self, session: Session, frame_id: int) -> np.ndarray:
        with self._lock:
            rgb = self._items.get(frame_id)
            if rgb is not None:
                self._items.move_to_end(frame_id)
                return rgb
        rgb = frame_rgb(session, frame_id)
        rgb.flags.writeable = False
        self._put(frame_id, rgb)
        return rgb

    def _put(self, frame_id: int, rgb: np.ndarray) -> None:
        with self._lock:
            self._items[frame_id] = rgb
            self._items.move_to_end(frame_id)
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def prefetch(self, video_id: int, indices: Sequence[int]) -> Future[None]:
        """Decode these frames in a background thread (so *next* is instant): one query for the
        JPEGs of those not held already. The future is done when they are in the cache."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="labeltool-prefetch")

        def _load() -> None:
            with self._lock:
                held = list(self._items)
            jpegs = self.store.read(lambda session: service.frame_jpegs_at(session, video_id, indices, skip=held))
            for fid, jpeg in jpegs.items():  # decoded outside the read transaction
                rgb = decode_jpeg_rgb(jpeg)
                rgb.flags.writeable = False
                self._put(fid, rgb)

        return self._pool.submit(_load)


def read_view(
    session: Session, user: SessionUser, video_id: int, frame_index: int, *, frames: FrameCache | None = None
) -> FrameView:
    """:func:`load_view` inside the caller's transaction."""
    frame, lane, labels_lane = open_frame(session, user, video_id, int(frame_index))
    labels = current_records(session, frame, labels_lane)
    video = frame.video
    rgb = frames.get(session, frame.id) if frames is not None else frame_rgb(session, frame.id)
    return FrameView(
        video_id=video.id, video_name=video.name, frame_id=frame.id, frame_index=frame.index,
        frame_count=video.frame_count, timestamp_s=frame.timestamp_s, source_index=frame.source_index,
        lane=lane, meta=video_meta(video), rgb=rgb, labels=labels,
    )


def load_view(
    store: Store, user: SessionUser, video_id: int, frame_index: int, *, frames: FrameCache | None = None
) -> FrameView:
    """The frame, both tools' labels and the video metadata (access checked), one read transaction."""
    return store.read(lambda session: read_view(session, user, video_id, frame_index, frames=frames))
