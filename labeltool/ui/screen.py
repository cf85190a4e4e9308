"""What a handler hands back to the page (:class:`Screen`), the named ways to build one, and the
guard that keeps a late answer from redrawing an older frame (:class:`EventOrder`).

Each builder says which parts of the page an answer changes; everything else stays as it is
in the browser (``gr.skip()``):

- :func:`status_screen` — only the status line (refused input, a storage fault, a nudge);
- :func:`light_screen` — a status change: header, status and page state, no pixels;
- :func:`frame_screen` — the frame redrawn: image, header, status, page state, points, and
  the paint editor as :class:`Paint` says;
- :func:`open_screen` — a frame opened from the video picker: :func:`frame_screen` plus the
  queue, the progress bar, the timeline and the video's metadata;
- :func:`queue_screen` — the queue table, progress bar and timeline (the refresh after every edit).

Images are encoded with OpenCV straight into Gradio's file cache (a path, not pixels, goes
to the browser).
"""

from __future__ import annotations

import enum
import threading
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, fields
from typing import Any

from labeltool.curate.frames import FrameView
from labeltool.curate.queue import FrameItem
from labeltool.images import rgb_to_jpeg, rgb_to_png
from labeltool.record import LabelRecord
from labeltool.ui import views
from labeltool.ui.paint import paint_src_html
from labeltool.ui.state import EditorState, PageState, Points


@dataclass
class Screen:
    """What changes on the page; ``None`` leaves a component as it is."""

    overview: Any = None
    header: Any = None
    status: Any = None
    view: PageState | None = None
    points: Points | None = None
    queue: Any = None
    progress: Any = None
    timeline: Any = None
    meta: Any = None
    editor: Any = None       # what the painter is to load (labeltool.ui.paint.paint_src_html)
    editor_state: EditorState | None = None
    paint_ack: Any = None    # the answer to a stroke (labeltool.ui.paint.paint_ack_html)
    videos: Any = None
    user: Any = None
    dashboard: Any = None
    lead_tools: Any = None   # the lead-only controls (Mark gold): visible for leads only

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def status_only(self) -> Screen:
        """The same answer without anything that redraws the frame (for a superseded event); a
        stroke's answer stays, so the painter learns the version its stroke made."""
        return Screen(status=self.status, paint_ack=self.paint_ack)

    def as_tuple(self, names: list[str]) -> tuple:
        """The values for Gradio, in ``names`` order: page state back to plain dicts, skips for ``None``."""
        import gradio as gr

        out = []
        for n in names:
            value = getattr(self, n)
            if isinstance(value, (PageState, EditorState)):
                value = value.to_value()
            out.append(gr.skip() if value is None else value)
        return tuple(out)


class Paint(enum.Enum):
    """What a frame redraw does to the paint editor."""

    FOLLOW = "follow"  # redraw it when the Paint tab is open (EditorState.active)
    REDRAW = "redraw"  # redraw it: the Paint tab was just opened
    KEEP = "keep"      # leave it: it holds the stroke just made, or only the points changed


def status_screen(message: str, kind: str = "ok", warnings: list[str] | None = None) -> Screen:
    return Screen(status=views.status_html(message, kind, warnings))


def light_screen(page: PageState, labels: dict[str, LabelRecord], *, message: str = "",
                 warnings: list[str] | None = None) -> Screen:
    """After a status change: the header (chips, versions) and page state; the pixels stay."""
    page = page.with_labels(labels)
    return Screen(header=views.frame_header(page, labels), status=views.status_html(message, "ok", warnings),
                  view=page)


def frame_screen(
    view: FrameView, tool: str, editor: EditorState, *, message: str = "", kind: str = "ok",
    warnings: list[str] | None = None, points: Points | None = None, paint: Paint = Paint.FOLLOW,
) -> Screen:
    """The frame redrawn with both tools' labels (and the editor, as ``paint`` says)."""
    page = PageState.of(view)
    points = list(points or [])
    screen = Screen(
        overview=cache_jpeg(views.overview_image(view, tool, points, opacity=editor.opacity, contour=editor.contour),
                            "frame.jpeg"),
        header=views.frame_header(page, view.labels), status=views.status_html(message, kind, warnings),
        view=page, points=points,
    )
    if paint is Paint.REDRAW or (paint is Paint.FOLLOW and editor.active):
        screen.editor = painter_screen(view, tool, editor)
    return screen


def painter_screen(view: FrameView, tool: str, editor: EditorState) -> str:
    """What the painter loads for ``tool`` on this frame (two images in Gradio's cache)."""
    bg, mask = views.editor_images(view, tool, opacity=editor.opacity, contour=editor.contour)
    return paint_src_html(video_id=view.video_id, frame_index=view.frame_index, frame_id=view.frame_id, tool=tool,
                          version=view.labels[tool].version, size_hw=view.size_hw,
                          background=cache_jpeg(bg, "paint.jpeg"), mask=cache_png(mask, "mask.png"))


def open_screen(view: FrameView, tool: str, editor: EditorState, items: list[FrameItem], *,
                message: str = "", gold: Iterable[int] = ()) -> Screen:
    """A frame opened from the picker: the frame, the queue, the progress bar, the timeline, the
    video's metadata (``gold``: frame ids to mark gold on the timeline; none for residents)."""
    screen = frame_screen(view, tool, editor, message=message)
    screen.queue, screen.progress = views.queue_html(items), views.progress_html(items)
    screen.timeline = views.timeline_html(items, view.video_id, gold=gold)
    screen.meta = views.meta_html(view)
    return screen


def queue_screen(items: list[FrameItem], video_id: int, *, gold: Iterable[int] = ()) -> Screen:
    """The queue, the progress bar and the timeline (the refresh after every edit)."""
    return Screen(queue=views.queue_html(items), progress=views.progress_html(items),
                  timeline=views.timeline_html(items, video_id, gold=gold))


def cache_jpeg(rgb: Any, name: str) -> str:
    """An RGB image as a JPEG file in Gradio's cache (OpenCV encodes it in ~2 ms); returns the path."""
    from gradio.processing_utils import save_bytes_to_cache
    from gradio.utils import get_upload_folder

    return save_bytes_to_cache(rgb_to_jpeg(rgb), name, get_upload_folder())


def cache_png(img: Any, name: str) -> str:
    """An RGB or RGBA image as a PNG file (fast, lossless) in Gradio's cache; returns the path."""
    from gradio.processing_utils import save_bytes_to_cache
    from gradio.utils import get_upload_folder

    return save_bytes_to_cache(rgb_to_png(img), name, get_upload_folder())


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
