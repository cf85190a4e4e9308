"""What a handler hands back to the page (:class:`Screen`), the UI's server options, and the
small page-state helpers the handlers share (pure, apart from writing images into Gradio's
file cache)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, fields
from typing import Any

from labeltool.curate.frames import FrameView
from labeltool.store import StoreError
from labeltool.ui.render import encode_jpeg, encode_png


@dataclass
class Screen:
    """What changes on the page; ``None`` leaves a component as it is."""

    overview: Any = None
    header: Any = None
    status: Any = None
    view: Any = None
    points: Any = None
    queue: Any = None
    progress: Any = None
    meta: Any = None
    editor: Any = None
    editor_state: Any = None
    videos: Any = None
    user: Any = None
    dashboard: Any = None

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def status_only(self) -> "Screen":
        """The same answer without anything that redraws the frame (for a superseded event)."""
        return Screen(status=self.status)

    def as_tuple(self, names: list[str]) -> tuple:
        import gradio as gr

        return tuple(gr.skip() if getattr(self, n) is None else getattr(self, n) for n in names)


@dataclass
class UiConfig:
    """Server-side options of the correction UI."""

    sam2: str | None = None     # SAM 2 hub id or save_pretrained folder; None = weight-free
    device: str = "auto"
    title: str = "labeltool · correction"


def state_view(view: FrameView) -> dict[str, Any]:
    return {
        "video_id": view.video_id, "frame_index": view.frame_index, "frame_id": view.frame_id,
        "frame_count": view.frame_count, "versions": view.versions, "lane": view.lane,
        "video_name": view.video_name, "timestamp_s": view.timestamp_s, "source_index": view.source_index,
    }


def light_view(state: dict, records: dict) -> FrameView:
    """The frame's header data after a status change, without reading pixels or the store."""
    return FrameView(
        video_id=state["video_id"], video_name=state["video_name"], frame_id=state["frame_id"],
        frame_index=state["frame_index"], frame_count=state["frame_count"], timestamp_s=state["timestamp_s"],
        source_index=state["source_index"], lane=state["lane"], meta={}, rgb=None, labels=dict(records),  # type: ignore[arg-type]
    )


def need_view(state: dict | None) -> dict:
    if not state or "video_id" not in state:
        raise StoreError("no frame is open: pick a video from the queue first")
    return state


def editor_state_of(editor_state: dict | None) -> dict:
    return dict(editor_state or {"active": False, "entries": []})


def edit_target(pending: dict) -> tuple:
    return (pending.get("kind"), pending.get("video_id"), pending.get("frame_index"), pending.get("tool"))


def cache_jpeg(img: Any, name: str) -> str:
    """The overview frame as a JPEG file in Gradio's cache (OpenCV encodes it in ~2 ms)."""
    from gradio.processing_utils import save_bytes_to_cache
    from gradio.utils import get_upload_folder

    return save_bytes_to_cache(encode_jpeg(img), name, get_upload_folder())


def cache_png(img: Any, name: str) -> str:
    """Encode with OpenCV (fast, lossless) straight into Gradio's file cache; returns the path."""
    from gradio.processing_utils import save_bytes_to_cache
    from gradio.utils import get_upload_folder

    return save_bytes_to_cache(encode_png(img), name, get_upload_folder())


class EventOrder:
    """Keeps a late answer from drawing an older frame over a newer one.

    Gradio runs different event listeners of one page concurrently, so an answer computed for
    the frame that was open (a redraw, a save) can arrive after the user moved to another
    frame. Every event takes a ticket when it starts; a navigation (open, next, jump) also
    marks the page's session. An answer whose ticket is older than the page's latest
    navigation is *superseded*: only its status line is shown (the edit it made is saved).
    """

    def __init__(self, max_sessions: int = 4096) -> None:
        self._lock = threading.Lock()
        self._ticket = 0
        self._last_nav: OrderedDict[str, int] = OrderedDict()
        self._max = max_sessions

    def begin(self, session: str | None, *, navigates: bool) -> int:
        with self._lock:
            self._ticket += 1
            if navigates and session is not None:
                self._last_nav[session] = self._ticket
                self._last_nav.move_to_end(session)
                while len(self._last_nav) > self._max:
                    self._last_nav.popitem(last=False)
            return self._ticket

    def superseded(self, session: str | None, ticket: int) -> bool:
        with self._lock:
            return session is not None and self._last_nav.get(session, 0) > ticket
