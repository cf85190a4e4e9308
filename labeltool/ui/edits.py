"""The saving events of the correction UI: every edit, the paint editor's strokes, Save.

:class:`EditHandlers` is the half of :class:`~labeltool.ui.handlers.UiHandlers` that changes
labels. Each event runs one :mod:`labeltool.curate` action through :meth:`EditHandlers.edit`,
which turns the outcome into a screen: a conflict shows the stored version, bad input changes
nothing but the status line, a full disk or a read-only database keeps the edit on the page
(:class:`~labeltool.ui.state.PendingEdit`) for **Save**.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

from sqlalchemy.exc import DBAPIError

from labeltool.curate import actions, flags, history
from labeltool.curate.actions import EditResult
from labeltool.curate.frames import FrameView
from labeltool.curate.users import SessionUser
from labeltool.record import TOOLS
from labeltool.store import Store, StoreError
from labeltool.store.faults import storage_fault
from labeltool.store.labels import EditConflict
from labeltool.ui.messages import SAVE_AGAIN, conflict_message, fault_message
from labeltool.ui.paint import PaintError, PaintStroke, paint_ack_html
from labeltool.ui.screen import Paint, Screen, frame_screen, light_screen, status_screen
from labeltool.ui.state import EditorState, PageState, PendingEdit, Points

POINT_MODES = {"Set tip": None, "Add + point": 1, "Add − point": 0}
Action = Callable[[SessionUser, PageState], EditResult]  # one saving action on the page's frame


class Cancels:
    """The running propagation of each page (by Gradio's session hash), so **Cancel** can stop it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._running: dict[str, threading.Event] = {}

    @contextmanager
    def watch(self, page_id: str) -> Iterator[threading.Event]:
        event = threading.Event()
        with self._lock:
            self._running[page_id] = event
        try:
            yield event
        finally:
            with self._lock:
                if self._running.get(page_id) is event:
                    del self._running[page_id]

    def cancel(self, page_id: str) -> bool:
        with self._lock:
            event = self._running.get(page_id)
        if event is None:
            return False
        event.set()
        return True


def need_page(page: PageState | None) -> PageState:
    if page is None:
        raise StoreError("no frame is open: pick a video from the queue first")
    return page


def version_of(page: PageState, tool: str) -> int:
    if tool not in page.versions:
        raise StoreError(f"the page did not say which {tool} label version it shows; reload the frame")
    return page.versions[tool]


class EditHandlers(ABC):
    """The events that save: :class:`~labeltool.ui.handlers.UiHandlers` provides the store, the user,
    the frame views and the SAM 2 refiner."""

    store: Store

    @abstractmethod
    def user(self, request: Any) -> SessionUser: ...

    @abstractmethod
    def view(self, user: SessionUser, video_id: int, index: int, *, prefetch: bool = True) -> FrameView: ...

    @abstractmethod
    def segmenter(self) -> Any: ...

    cancels: Cancels

    # -- edits ------------------------------------------------------------------------------
    def edit(self, request: Any, page: PageState | None, tool: str, editor: EditorState | None, fn: Action,
             *, points: Points | None = None, paint: Paint = Paint.FOLLOW, light: bool = False,
             pending: PendingEdit | None = None, retry: str = "press the same button again") -> Screen:
        """Run one saving action; conflicts show the stored version, bad input changes nothing.

        A full disk or a read-only database leaves the page as it is but for the status line
        (and, when given, keeps ``pending`` in the editor state for :meth:`on_save`).
        ``light``: a status change, answered without pixels (:func:`light_screen`).
        """
        user, editor = self.user(request), editor or EditorState()
        try:
            page = need_page(page)
            result = fn(user, page)
        except EditConflict as exc:
            view = self.view(user, page.video_id, page.frame_index)
            return frame_screen(view, tool, editor, kind="error", message=conflict_message(exc))
        except StoreError as exc:  # ActionError, AccessDenied, RefineError wrapped: nothing written
            return status_screen(str(exc), "error")
        except DBAPIError as exc:
            fault = storage_fault(exc)
            if fault is None:
                raise
            screen = status_screen(fault_message(fault, retry, kept=pending.what if pending else None), "error")
            if pending is not None:
                screen.editor_state = editor.with_pending(pending)
            return screen
        # The queue table and progress bar are not part of the answer: every edit event is
        # followed by its own queue refresh (``then_queue`` in labeltool.ui.app).
        if light and set(result.records) == set(TOOLS):
            screen = light_screen(page, result.records, message=result.message, warnings=result.warnings)
        else:
            view = self.view(user, page.video_id, page.frame_index, prefetch=False)
            screen = frame_screen(view, tool, editor, message=result.message, warnings=result.warnings,
                                  points=points, paint=paint)
        if pending is not None and editor.pending is not None and editor.pending.target == pending.target:
            screen.editor_state = (screen.editor_state or editor).with_pending(None)  # saved: nothing waits now
        return screen

    def on_click(self, page: PageState | None, tool: str, mode: str, points: Points, editor: EditorState | None,
                 evt: Any, request: Any) -> Screen:
        index = getattr(evt, "index", None)
        if page is None or not isinstance(index, (list, tuple)) or len(index) != 2:
            return status_screen("click on the frame image to set a tip or a point", "error")
        x, y = float(index[0]), float(index[1])
        label = POINT_MODES.get(mode)
        if label is None:
            return self.save_tip(request, page, tool, editor, (x, y), tool=tool, version=None, points=points)
        user = self.user(request)
        view = self.view(user, page.video_id, page.frame_index)
        h, w = view.size_hw
        if not (0 <= x < w and 0 <= y < h):
            return status_screen(f"the click at ({x:.0f}, {y:.0f}) is outside the {w}x{h} frame", "error")
        points = [*(points or []), [x, y, label]]
        n_pos = sum(1 for p in points if p[2])
        plural = "s" if len(points) != 1 else ""
        msg = f"{len(points)} point{plural} ({n_pos} +, {len(points) - n_pos} −): press Refine (f) to apply"
        return frame_screen(view, tool, editor or EditorState(), message=msg, kind="info", points=points,
                            paint=Paint.KEEP)

    def save_tip(self, request: Any, page: PageState, shown_tool: str, editor: EditorState | None,
                 tip_xy: tuple[float, float], *, tool: str, version: int | None, points: Points | None = None) -> Screen:
        """Set ``tool``'s tip on the frame ``page`` names (``version``: the page's, by default)."""
        x, y = float(tip_xy[0]), float(tip_xy[1])
        pending = PendingEdit(
            video_id=page.video_id, frame_index=page.frame_index, tool=tool,
            version=version if version is not None else page.versions.get(tool, 0),
            tip_xy=(x, y), what=f"Your {tool} tip at ({x:.0f}, {y:.0f})",
        )
        return self.edit(request, page, shown_tool, editor, points=points, pending=pending, retry=SAVE_AGAIN,
                         fn=lambda u, p: actions.set_tip(self.store, u, p.video_id, p.frame_index, tool,
                                                         pending.version, (x, y)))

    def on_save(self, value: Any, page: PageState | None, tool: str, editor: EditorState | None,
                request: Any) -> Screen:
        """Save again what a full disk or a read-only database left unsaved.

        A tip kept in the editor state is saved on its own frame (with the version it was set
        on, so a change made meanwhile is a conflict); on the Paint tab the painter's last stroke
        (``value``, its whole mask) is saved as a stroke is. Anything else was saved as it was made.
        """
        self.user(request)  # only a logged-in user learns what waits
        editor = editor or EditorState()
        pending = editor.pending
        if pending is not None:
            if page is None or (page.video_id, page.frame_index) != (pending.video_id, pending.frame_index):
                page = replace(page or PageState(video_id=0, frame_index=0, frame_id=0, frame_count=0),
                               video_id=pending.video_id, frame_index=pending.frame_index)
            return self.save_tip(request, page, tool, editor, pending.tip_xy, tool=pending.tool,
                                 version=pending.version)
        if editor.active and isinstance(value, str) and value.strip():
            return self.on_paint(value, page, tool, editor, request)
        return status_screen("nothing waits to be saved: every change is saved as you make it", "info")

    def on_refine(self, page: PageState | None, tool: str, points: Points, editor: EditorState | None,
                  request: Any) -> Screen:
        if not points:
            return status_screen("add + or − points on the frame first (Review tab)", "error")
        pts = [(float(x), float(y), int(lab)) for x, y, lab in points]
        return self.edit(request, page, tool, editor, fn=lambda u, p: actions.refine_with_points(
            self.store, u, p.video_id, p.frame_index, tool, version_of(p, tool), pts, refiner=self.segmenter()))

    def on_clear_points(self, page: PageState | None, tool: str, points: Points | None, editor: EditorState | None,
                        request: Any) -> Screen:
        if page is None:
            return Screen()
        user = self.user(request)
        if not points:  # nothing to clear: leave the frame alone (an Esc must not redraw an older frame)
            return status_screen("no points to clear", "info")
        return frame_screen(self.view(user, page.video_id, page.frame_index), tool, editor or EditorState(),
                            message="points cleared", kind="info", paint=Paint.KEEP)

    def on_status(self, page: PageState | None, tool: str, editor: EditorState | None, status: str,
                  request: Any) -> Screen:
        return self.edit(request, page, tool, editor, light=True, fn=lambda u, p: actions.set_status(
            self.store, u, p.video_id, p.frame_index, tool, version_of(p, tool), status))

    def on_absent(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        return self.edit(request, page, tool, editor, fn=lambda u, p: actions.mark_absent(
            self.store, u, p.video_id, p.frame_index, tool, version_of(p, tool)))

    def on_occluded(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        """Toggle the tool occluded (in the scene, hidden) / visible."""
        return self.edit(request, page, tool, editor, fn=lambda u, p: flags.set_occluded(
            self.store, u, p.video_id, p.frame_index, tool, version_of(p, tool)))

    def on_difficult(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        """Toggle the frame difficult (both tools' labels, one transaction)."""
        return self.edit(request, page, tool, editor, light=True, fn=lambda u, p: flags.set_difficult(
            self.store, u, p.video_id, p.frame_index, p.versions))

    def on_clear_tip(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        return self.edit(request, page, tool, editor, fn=lambda u, p: actions.set_tip(
            self.store, u, p.video_id, p.frame_index, tool, version_of(p, tool), None))

    def on_frame_status(self, page: PageState | None, tool: str, editor: EditorState | None, status: str,
                        request: Any) -> Screen:
        return self.edit(request, page, tool, editor, light=True, fn=lambda u, p: actions.set_frame_status(
            self.store, u, p.video_id, p.frame_index, p.versions, status))

    def on_swap(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        return self.edit(request, page, tool, editor, fn=lambda u, p: actions.swap_tools(
            self.store, u, p.video_id, p.frame_index, p.versions))

    def on_undo(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        return self.edit(request, page, tool, editor, fn=lambda u, p: history.undo(
            self.store, u, p.video_id, p.frame_index, p.versions))

    def on_redo(self, page: PageState | None, tool: str, editor: EditorState | None, request: Any) -> Screen:
        return self.edit(request, page, tool, editor, fn=lambda u, p: history.redo(
            self.store, u, p.video_id, p.frame_index, p.versions))

    def on_propagate(self, page: PageState | None, tool: str, editor: EditorState | None, n_frames: Any,
                     min_confidence: Any, request: Any) -> Screen:
        """Propagate the tool to the next N frames, stopping below ``min_confidence``; **Cancel**
        (another event of this page) stops it."""
        from labeltool.curate.propagation import MIN_CONFIDENCE, propagate

        page_id = getattr(request, "session_hash", None) or "-"
        try:
            threshold = MIN_CONFIDENCE if min_confidence in (None, "") else float(min_confidence)
        except (TypeError, ValueError):
            return status_screen(f"{min_confidence!r} is not a confidence; give a number from 0 to 1", "error")

        def _run(u: SessionUser, p: PageState) -> EditResult:
            seg = self.segmenter()
            with self.cancels.watch(page_id) as cancelled:
                res = propagate(self.store, u, p.video_id, p.frame_index, tool, int(n_frames or 0),
                                segmenter=getattr(seg, "segmenter", None), min_confidence=threshold,
                                should_stop=cancelled.is_set)
            return EditResult(records={}, changed=True, message=res.message)

        return self.edit(request, page, tool, editor, fn=_run, paint=Paint.KEEP)

    def on_cancel_propagation(self, request: Any) -> Screen:
        """Stop this page's running propagation after the frame it is on (what is done is kept)."""
        self.user(request)
        if self.cancels.cancel(getattr(request, "session_hash", None) or "-"):
            return status_screen("cancelling the propagation: it stops after the frame it is on", "info")
        return status_screen("no propagation is running on this page", "info")

    def on_paint(self, value: Any, page: PageState | None, tool: str, editor: EditorState | None,
                 request: Any) -> Screen:
        """A brush or eraser stroke: save the painted mask to the frame it was painted on.

        ``value`` is the painter's stroke (:class:`~labeltool.ui.paint.PaintStroke` JSON): the
        tool's whole mask with its frame and the label version it was painted on. Every answer
        carries an acknowledgement for the painter (the version the stroke made, or that it was
        kept unsaved), so it sends its next stroke on the right version.
        """
        user, editor = self.user(request), editor or EditorState()
        try:
            stroke = PaintStroke.parse(value)
        except PaintError as exc:
            return status_screen(str(exc), "error")
        what = f"Your painted {stroke.tool} mask (frame {stroke.frame_index})"

        def answer(screen: Screen, *, version: int | None, saved: bool, error: str = "") -> Screen:
            screen.paint_ack = paint_ack_html(stroke, version=version, saved=saved, error=error)
            return screen

        try:
            result = actions.save_mask(self.store, user, stroke.video_id, stroke.frame_index, stroke.tool,
                                       stroke.version, stroke.mask())
        except EditConflict as exc:  # show the stored label, on the painter too
            screen = status_screen(conflict_message(exc, what="Stroke"), "error")
            if page is not None and (page.video_id, page.frame_index) == (stroke.video_id, stroke.frame_index):
                view = self.view(user, page.video_id, page.frame_index)
                screen = frame_screen(view, tool, editor, kind="error", message=conflict_message(exc, what="Stroke"),
                                      paint=Paint.REDRAW if editor.active else Paint.KEEP)
            return answer(screen, version=exc.current.version, saved=False, error="conflict")
        except StoreError as exc:
            return answer(status_screen(str(exc), "error"), version=None, saved=False, error="refused")
        except DBAPIError as exc:  # the painter keeps the mask: Save sends it again
            fault = storage_fault(exc)
            if fault is None:
                raise
            return answer(status_screen(fault_message(fault, SAVE_AGAIN, kept=what), "error"),
                          version=None, saved=False, error="fault")
        saved = result.records[stroke.tool].version
        on_page = page is not None and page.frame_id == stroke.frame_id
        if not on_page:
            note = f"saved your stroke on frame {stroke.frame_index} ({stroke.tool} v{saved})"
            return answer(status_screen(note if result.changed else result.message), version=saved, saved=True)
        view = self.view(user, page.video_id, page.frame_index)
        screen = frame_screen(view, tool, editor, message=result.message, warnings=result.warnings, paint=Paint.KEEP)
        return answer(screen, version=saved, saved=True)
