"""Gradio event handlers: resolve the user, call :mod:`labeltool.curate`, describe the screen.

Loading and navigation are here; the events that save are :mod:`labeltool.ui.edits`.

Each handler takes the page's typed state (:mod:`labeltool.ui.state`; converted from what
Gradio holds by :mod:`labeltool.ui.app`) and returns a :class:`~labeltool.ui.screen.Screen`
built by one of the named builders of :mod:`labeltool.ui.screen`; fields left ``None`` are
not touched in the browser, so a refused edit changes nothing on the page but the status
line. Who the user is comes from the session cookie on every call (:func:`require_user`).

On PostgreSQL every statement and every transaction is a round trip, so the handlers that only
read (open page, next frame, queue refresh) check the session and read what they show in one
read transaction (:meth:`UiHandlers.read`).
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from sqlalchemy.orm import Session

from labeltool.curate.frames import FrameCache, FrameView, load_view, read_view
from labeltool.curate.gold import timeline_gold_in
from labeltool.curate.queue import (
    PICKER_LIMIT,
    FrameItem,
    QueueCache,
    frame_items_for,
    next_unfinished,
    pick_list,
    visible_videos,
)
from labeltool.curate.users import SessionUser
from labeltool.store import Store, StoreError
from labeltool.ui import views
from labeltool.ui.auth import require_user, require_user_in
from labeltool.ui.edits import POINT_MODES, Cancels, EditHandlers, need_page
from labeltool.ui.screen import (
    EventOrder,
    Paint,
    Screen,
    frame_screen,
    open_screen,
    queue_screen,
    status_screen,
)
from labeltool.ui.state import EditorState, PageState, Points

T = TypeVar("T")


@dataclass(frozen=True)
class _Opened:
    """What opening a frame read: the frame view, the video's frame items (when asked), its gold frames."""

    view: FrameView
    items: list[FrameItem]
    gold: set[int]


@dataclass
class UiConfig:
    """Server-side options of the correction UI."""

    sam2: str | None = None     # SAM 2 hub id or save_pretrained folder; None = weight-free
    device: str = "auto"
    title: str = "labeltool · correction"


class UiHandlers(EditHandlers):
    """Event handlers over one store (shared by every browser session): loading and navigation
    here, the saving events in :class:`~labeltool.ui.edits.EditHandlers`."""

    def __init__(self, store: Store, config: UiConfig | None = None) -> None:
        self.store = store
        self.config = config or UiConfig()
        self._sam2: Any = None
        self._sam2_lock = threading.Lock()
        self.frames = FrameCache(store)
        self.queue = QueueCache()  # frame items per video and lane, re-read only where labels changed
        self.timings: deque[tuple[str, float]] = deque(maxlen=2000)  # (handler, seconds) of recent events
        self.order = EventOrder()  # late answers never redraw an older frame (see app.wire)
        self.cancels = Cancels()   # running propagations, by page

    # -- helpers --------------------------------------------------------------------------
    def user(self, request: Any) -> SessionUser:
        return require_user(request, self.store)

    def read(self, request: Any, fn: Callable[[Session, SessionUser], T]) -> T:
        """``fn(session, user)`` in one read transaction that also checks the request's session."""
        return self.store.read(lambda session: fn(session, require_user_in(session, request)))

    def view(self, user: SessionUser, video_id: int, index: int, *, prefetch: bool = True) -> FrameView:
        """Load a frame view through the decoded-frame cache; decode the neighbours meanwhile."""
        view = load_view(self.store, user, int(video_id), int(index), frames=self.frames)
        if prefetch:
            self.prefetch(view)
        return view

    def prefetch(self, view: FrameView) -> None:
        """Decode the frames around ``view`` in the background (so *next* is instant)."""
        near = [i for i in (view.frame_index + 1, view.frame_index + 2, view.frame_index - 1) if 0 <= i < view.frame_count]
        self.frames.prefetch(view.video_id, near)

    def items(self, user: SessionUser, video_id: int) -> list[FrameItem]:
        """The video's frame items in the lane this user edits (access checked)."""
        return self.store.read(lambda s: frame_items_for(s, user, video_id, self.queue))

    def segmenter(self) -> Any:
        """The SAM 2 segmenter when configured (loaded once, on first use)."""
        if not self.config.sam2:
            return None
        with self._sam2_lock:
            if self._sam2 is None:
                from labeltool.refine import Sam2Refiner

                self._sam2 = Sam2Refiner.from_pretrained(self.config.sam2, self.config.device)
            return self._sam2

    def _open_in(self, session: Session, user: SessionUser, video_id: int, index: int | None,
                 with_queue: bool) -> _Opened:
        """What opening a frame reads (``index=None``: the first unfinished one), in the caller's transaction."""
        items = frame_items_for(session, user, video_id, self.queue) if with_queue or index is None else []
        if index is None:
            nxt = next_unfinished(items)
            index = nxt.index if nxt else 0
        view = read_view(session, user, int(video_id), int(index), frames=self.frames)
        gold = timeline_gold_in(session, user, video_id) if with_queue else set()
        return _Opened(view, items, gold)

    def _screen(self, opened: _Opened | StoreError, tool: str, editor: EditorState | None, with_queue: bool) -> Screen:
        if isinstance(opened, StoreError):
            return status_screen(str(opened), "error")
        self.prefetch(opened.view)
        if not with_queue:
            return frame_screen(opened.view, tool, editor or EditorState())
        return open_screen(opened.view, tool, editor or EditorState(), opened.items, gold=opened.gold)

    def _open(self, request: Any, video_id: int, index: int | None, tool: str, editor: EditorState | None,
              *, with_queue: bool = True) -> Screen:
        """Open a frame (``index=None``: the first unfinished one) with or without the queue, one transaction."""
        def read(session: Session, user: SessionUser) -> _Opened | StoreError:
            try:
                return self._open_in(session, user, video_id, index, with_queue)
            except StoreError as exc:
                return exc

        return self._screen(self.read(request, read), tool, editor, with_queue)

    # -- page load and navigation ---------------------------------------------------------
    def on_load(self, tool: str, editor: EditorState | None, request: Any) -> Screen:
        import gradio as gr

        def read(session: Session, user: SessionUser) -> tuple[SessionUser, list, int | None, _Opened | StoreError | None]:
            vids = visible_videos(session, user)
            if not vids:
                return user, vids, None, None
            video_id, index = _deep_link(request, {v.video_id for v in vids})
            video_id = vids[0].video_id if video_id is None else video_id
            try:
                return user, vids, video_id, self._open_in(session, user, video_id, index, True)
            except StoreError as exc:
                return user, vids, video_id, exc

        user, vids, video_id, opened = self.read(request, read)
        lead = user.role == "lead"
        if not vids:
            screen = status_screen("no videos are assigned to you yet; ask a lead to assign one", "warn")
            screen.videos = gr.update(choices=[], value=None)
        else:
            screen = self._screen(opened, tool, editor, True)
            screen.videos = gr.update(choices=views.video_choices(pick_list(vids, keep=video_id)), value=video_id)
        screen.user, screen.dashboard = views.user_html(user), gr.update(visible=lead)
        screen.lead_tools = gr.update(visible=lead)
        return screen

    def on_mark_gold(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        """A lead marks the frame on screen gold (its lane-0 labels become the reference)."""
        from labeltool.curate.gold import mark_from_page

        try:
            p = need_page(page)
            return status_screen(mark_from_page(self.store, self.user(request), p.video_id, p.frame_index), "ok")
        except StoreError as exc:
            return status_screen(str(exc), "error")

    def on_find(self, text: Any, page: PageState | None, request: Any) -> Screen:
        """The video picker narrowed to the names holding ``text`` (the open video stays listed)."""
        import gradio as gr

        user = self.user(request)
        vids = self.store.read(lambda s: visible_videos(s, user))
        keep = page.video_id if page is not None else None
        needle = str(text or "").strip()
        found = pick_list(vids, needle, keep=keep)
        matching = sum(needle.lower() in it.name.lower() for it in vids)
        screen = status_screen(f"{matching} of {len(vids)} videos match {needle!r}"
                               + (f" (the first {PICKER_LIMIT} listed)" if matching > PICKER_LIMIT else ""), "ok")
        screen.videos = gr.update(choices=views.video_choices(found), value=keep)
        return screen

    def on_video(self, video_id: Any, tool: str, editor: EditorState | None, request: Any) -> Screen:
        if video_id in (None, ""):
            return Screen()
        return self._open(request, int(video_id), None, tool, editor)

    def on_step(self, page: PageState | None, tool: str, editor: EditorState | None, delta: int,
                request: Any) -> Screen:
        page = need_page(page)
        index = min(max(page.frame_index + int(delta), 0), page.frame_count - 1)
        if index == page.frame_index:
            return status_screen(f"this is the {'last' if delta > 0 else 'first'} frame of the video", "warn")
        return self._open(request, page.video_id, index, tool, editor, with_queue=False)

    def on_jump(self, page: PageState | None, tool: str, editor: EditorState | None, number: Any,
                request: Any) -> Screen:
        page = need_page(page)
        try:
            index = int(float(number))
        except (TypeError, ValueError):
            return status_screen(f"{number!r} is not a frame number; type a whole number", "error")
        if not 0 <= index < page.frame_count:
            return status_screen(f"frame {index} does not exist; this video has frames 0..{page.frame_count - 1}",
                                 "error")
        return self._open(request, page.video_id, index, tool, editor, with_queue=False)

    def on_next_unfinished(self, page: PageState | None, tool: str, editor: EditorState | None,
                           request: Any) -> Screen:
        page, user = need_page(page), self.user(request)
        try:
            nxt = next_unfinished(self.items(user, page.video_id), page.frame_index)
        except StoreError as exc:
            return status_screen(str(exc), "error")
        if nxt is None:
            return status_screen("every frame of this video is done", "ok")
        return frame_screen(self.view(user, page.video_id, nxt.index), tool, editor or EditorState())

    def on_queue(self, page: PageState | None, request: Any) -> Screen:
        """Queue and progress only (run right after every edit)."""
        if page is None:
            return Screen()
        items, gold = self.read(request, lambda session, user: (
            frame_items_for(session, user, page.video_id, self.queue), timeline_gold_in(session, user, page.video_id)))
        return queue_screen(items, page.video_id, gold=gold)

    def on_tool(self, page: PageState | None, tool: str, points: Points, editor: EditorState | None,
                request: Any) -> Screen:
        if page is None:
            return Screen()
        user = self.user(request)
        return frame_screen(self.view(user, page.video_id, page.frame_index), tool, editor or EditorState(),
                            points=points)

    def on_display(self, page: PageState | None, tool: str, points: Points, editor: EditorState | None,
                   opacity_pct: Any, contour: Any, request: Any) -> Screen:
        """The mask opacity (percent) or contours-only changed: kept for the page, frame redrawn."""
        editor = (editor or EditorState()).with_display(_fraction(opacity_pct, editor), contour)
        if page is None:
            return Screen(editor_state=editor)
        user = self.user(request)
        screen = frame_screen(self.view(user, page.video_id, page.frame_index), tool, editor, points=points)
        screen.status, screen.editor_state = None, editor
        return screen

    def on_tab(self, page: PageState | None, tool: str, editor: EditorState | None, active: bool,
               request: Any) -> Screen:
        editor = (editor or EditorState()).with_active(active)
        if not active or page is None:
            return Screen(editor_state=editor)
        user = self.user(request)
        screen = frame_screen(self.view(user, page.video_id, page.frame_index), tool, editor, paint=Paint.REDRAW)
        screen.status, screen.editor_state = None, editor
        return screen


def _fraction(pct: Any, editor: EditorState | None) -> float:
    try:
        return float(pct) / 100.0
    except (TypeError, ValueError):
        return (editor or EditorState()).opacity


__all__ = ["POINT_MODES", "Screen", "UiConfig", "UiHandlers"]


def _deep_link(request: Any, visible: set[int]) -> tuple[int | None, int | None]:
    """``/?video=ID&frame=N`` (the dashboard's links): the video (if this user may open it) and frame."""
    try:  # a request built without a query string (a direct call) has none
        params = getattr(request, "query_params", None) or {}
    except KeyError:
        return None, None
    try:
        video_id = int(params.get("video")) if params.get("video") else None
        index = int(params.get("frame")) if params.get("frame") not in (None, "") else None
    except (TypeError, ValueError):
        return None, None
    if video_id not in visible:
        return None, None
    return video_id, index
