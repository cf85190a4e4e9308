"""Gradio event handlers: resolve the user, call :mod:`labeltool.curate`, describe the screen.

Each handler returns a :class:`Screen`; fields left ``None`` are not touched in the browser
(``gr.skip()``), so a refused edit changes nothing on the page but the status line. The
page state the browser holds is only *which* frame is shown and the label versions it
shows; who the user is comes from the session cookie on every call (:func:`require_user`).
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

from sqlalchemy.exc import DBAPIError

from labeltool.curate import actions, history
from labeltool.curate.frames import FrameCache, FrameView, load_view
from labeltool.curate.queue import frame_items, next_unfinished, visible_videos
from labeltool.curate.users import SessionUser, lane_for
from labeltool.record import TOOLS
from labeltool.store import Store, StoreError
from labeltool.store.faults import storage_fault
from labeltool.store.labels import EditConflict
from labeltool.ui import views
from labeltool.ui.auth import require_user
from labeltool.ui.messages import SAVE_AGAIN, conflict_message, fault_message
from labeltool.ui.render import LayerError, editor_layers_to_mask, image_signature
from labeltool.ui.screen import (
    EventOrder,
    Screen,
    UiConfig,
    cache_jpeg,
    cache_png,
    edit_target,
    editor_state_of,
    light_view,
    need_view,
    state_view,
)

MAX_EDITOR_ENTRIES = 8
POINT_MODES = {"Set tip": None, "Add + point": 1, "Add − point": 0}


class UiHandlers:
    """Event handlers over one store (shared by every browser session)."""

    def __init__(self, store: Store, config: UiConfig | None = None) -> None:
        self.store = store
        self.config = config or UiConfig()
        self._sam2: Any = None
        self._sam2_lock = threading.Lock()
        self.frames = FrameCache(store)
        self.timings: deque[tuple[str, float]] = deque(maxlen=2000)  # (handler, seconds) of recent events
        self.order = EventOrder()  # late answers never redraw an older frame (see app.wire)

    def view(self, user: SessionUser, video_id: int, index: int, *, prefetch: bool = True) -> FrameView:
        """Load a frame view through the decoded-frame cache; decode the neighbours meanwhile."""
        view = load_view(self.store, user, int(video_id), int(index), frames=self.frames)
        if prefetch:
            near = [i for i in (view.frame_index + 1, view.frame_index + 2, view.frame_index - 1) if 0 <= i < view.frame_count]
            self.frames.prefetch(view.video_id, near)
        return view

    # -- helpers --------------------------------------------------------------------------
    def user(self, request: Any) -> SessionUser:
        return require_user(request, self.store)

    def segmenter(self) -> Any:
        """The SAM 2 segmenter when configured (loaded once, on first use)."""
        if not self.config.sam2:
            return None
        with self._sam2_lock:
            if self._sam2 is None:
                from labeltool.refine import Sam2Refiner

                self._sam2 = Sam2Refiner.from_pretrained(self.config.sam2, self.config.device)
            return self._sam2

    def render(
        self, user: SessionUser, view: FrameView, tool: str, editor_state: dict | None, *,
        message: str = "", kind: str = "ok", warnings: list[str] | None = None,
        points: list | None = None, queue: bool = False, editor: bool | None = None, light: bool = False,
        meta: bool = True,
    ) -> Screen:
        points = points or []
        screen = Screen(header=views.frame_header(view), status=views.status_html(message, kind, warnings),
                        view=state_view(view))
        if queue:
            items = self.store.read(lambda s: frame_items(s, view.video_id, view.lane))
            screen.queue = views.queue_html(items)
            screen.progress = views.progress_html(items)
        if light:  # a status change: the pixels on screen stay as they are
            return screen
        screen.overview = cache_jpeg(views.overview_image(view, tool, points), "frame.jpeg")
        screen.points = points
        if meta:
            screen.meta = views.meta_html(view)
        est = dict(editor_state or {"active": False, "entries": []})
        if editor if editor is not None else est.get("active"):
            value = views.editor_value(view, tool)
            sig = image_signature(value["background"])
            value = {"background": cache_png(value["background"], "frame.png"),
                     "layers": [cache_png(value["layers"][0], "mask.png")], "composite": None}
            entry = {"sig": sig, "video_id": view.video_id,
                     "frame_index": view.frame_index, "frame_id": view.frame_id, "tool": tool,
                     "version": view.labels[tool].version}
            est["entries"] = ([entry] + [e for e in est.get("entries", []) if e["sig"] != entry["sig"]])[:MAX_EDITOR_ENTRIES]
            screen.editor, screen.editor_state = value, est
        return screen

    def _open(self, request: Any, video_id: int, index: int | None, tool: str, editor_state: dict | None,
              *, message: str = "", queue: bool = True, meta: bool = True) -> Screen:
        user = self.user(request)
        try:
            if index is None:
                nxt = next_unfinished(self.items(user, video_id))
                index = nxt.index if nxt else 0
            view = self.view(user, int(video_id), int(index))
        except StoreError as exc:
            return Screen(status=views.status_html(str(exc), "error"))
        return self.render(user, view, tool, editor_state, message=message, queue=queue, meta=meta)

    # -- page load and navigation ---------------------------------------------------------
    def on_load(self, tool: str, editor_state: dict | None, request: Any) -> Screen:
        import gradio as gr

        user = self.user(request)
        vids = self.store.read(lambda s: visible_videos(s, user))
        screen = Screen(user=views.user_html(user), dashboard=gr.update(visible=user.role == "lead"))
        if not vids:
            screen.videos = gr.update(choices=[], value=None)
            screen.status = views.status_html("no videos are assigned to you yet; ask a lead to assign one", "warn")
            return screen
        opened = self._open(request, vids[0].video_id, None, tool, editor_state)
        opened.user, opened.dashboard = screen.user, screen.dashboard
        opened.videos = gr.update(choices=views.video_choices(vids), value=vids[0].video_id)
        return opened

    def on_video(self, video_id: Any, tool: str, editor_state: dict | None, request: Any) -> Screen:
        if video_id in (None, ""):
            return Screen()
        return self._open(request, int(video_id), None, tool, editor_state)

    def on_step(self, state: dict | None, tool: str, editor_state: dict | None, delta: int, request: Any) -> Screen:
        st = need_view(state)
        index = min(max(int(st["frame_index"]) + int(delta), 0), int(st["frame_count"]) - 1)
        if index == st["frame_index"]:
            edge = "last" if delta > 0 else "first"
            return Screen(status=views.status_html(f"this is the {edge} frame of the video", "warn"))
        return self._open(request, st["video_id"], index, tool, editor_state, queue=False, meta=False)

    def on_jump(self, state: dict | None, tool: str, editor_state: dict | None, number: Any, request: Any) -> Screen:
        st = need_view(state)
        try:
            index = int(float(number))
        except (TypeError, ValueError):
            return Screen(status=views.status_html(f"{number!r} is not a frame number; type a whole number", "error"))
        if not 0 <= index < int(st["frame_count"]):
            return Screen(status=views.status_html(
                f"frame {index} does not exist; this video has frames 0..{int(st['frame_count']) - 1}", "error"))
        return self._open(request, st["video_id"], index, tool, editor_state, queue=False)

    def on_next_unfinished(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        st = need_view(state)
        user = self.user(request)
        try:
            items = self.items(user, st["video_id"])
        except StoreError as exc:
            return Screen(status=views.status_html(str(exc), "error"))
        nxt = next_unfinished(items, st["frame_index"])
        if nxt is None:
            return Screen(status=views.status_html("every frame of this video is done", "ok"))
        view = self.view(user, st["video_id"], nxt.index)
        return self.render(user, view, tool, editor_state, queue=True)

    def on_queue(self, state: dict | None, request: Any) -> Screen:
        """Queue and progress only (run right after a light save)."""
        if not state:
            return Screen()
        items = self.items(self.user(request), state["video_id"])
        return Screen(queue=views.queue_html(items), progress=views.progress_html(items))

    def items(self, user: SessionUser, video_id: int) -> list:
        """The video's frame items in the lane this user edits (access checked)."""
        return self.store.read(lambda s: frame_items(s, video_id, lane_for(s, user, video_id)))

    def on_tool(self, state: dict | None, tool: str, points: list, editor_state: dict | None, request: Any) -> Screen:
        if not state:
            return Screen()
        user = self.user(request)
        view = self.view(user, state["video_id"], state["frame_index"])
        return self.render(user, view, tool, editor_state, points=points)

    def on_tab(self, state: dict | None, tool: str, editor_state: dict | None, active: bool, request: Any) -> Screen:
        est = dict(editor_state or {"entries": []})
        est["active"] = bool(active)
        if not active or not state:
            return Screen(editor_state=est)
        user = self.user(request)
        view = self.view(user, state["video_id"], state["frame_index"])
        screen = self.render(user, view, tool, est, editor=True)
        screen.status = None
        return screen

    # -- edits ------------------------------------------------------------------------------
    def edit(self, request: Any, state: dict | None, tool: str, editor_state: dict | None, fn: Any,
             *, points: list | None = None, reload_editor: bool = True, light: bool = False,
             pending: dict | None = None, retry: str = "press the same button again") -> Screen:
        """Run one saving action; conflicts show the stored version, bad input changes nothing.

        A full disk or a read-only database leaves the page as it is but for the status line
        (and, when given, keeps ``pending`` in the editor state for :meth:`on_save`).
        """
        user = self.user(request)
        try:
            st = need_view(state)
            result = fn(user, st)
        except EditConflict as exc:
            view = self.view(user, state["video_id"], state["frame_index"])
            return self.render(user, view, tool, editor_state, kind="error", queue=True, editor=None,
                               message=conflict_message(exc))
        except StoreError as exc:  # ActionError, AccessDenied, RefineError wrapped: nothing written
            return Screen(status=views.status_html(str(exc), "error"))
        except DBAPIError as exc:
            fault = storage_fault(exc)
            if fault is None:
                raise
            kept = pending.get("what") if pending else None
            screen = Screen(status=views.status_html(fault_message(fault, retry, kept=kept), "error"))
            if pending is not None:
                screen.editor_state = {**editor_state_of(editor_state), "pending": pending}
            return screen
        screen = self._after_edit(user, st, tool, editor_state, result, points=points,
                                  reload_editor=reload_editor, light=light)
        waiting = (editor_state or {}).get("pending")
        if pending is not None and waiting and edit_target(waiting) == edit_target(pending):  # saved: nothing waits now
            screen.editor_state = {k: v for k, v in (screen.editor_state or editor_state).items() if k != "pending"}
        return screen

    def _after_edit(self, user: SessionUser, st: dict, tool: str, editor_state: dict | None, result: Any, *,
                    points: list | None, reload_editor: bool, light: bool) -> Screen:
        """The screen after a saved change: the light status-only update or the reloaded frame.

        The queue table and progress bar are not part of the answer: every edit event is
        followed by its own queue refresh (``then_queue`` in :mod:`labeltool.ui.app`), so the
        saved edit is on screen before the table is recomputed.
        """
        if light and set(result.records) == set(TOOLS):
            view = light_view(st, result.records)
            return self.render(user, view, tool, editor_state, message=result.message, warnings=result.warnings,
                               light=True)
        view = self.view(user, st["video_id"], st["frame_index"], prefetch=False)
        return self.render(user, view, tool, editor_state, message=result.message, warnings=result.warnings,
                           points=points, editor=None if reload_editor else False, light=light, meta=False)

    def on_click(self, state: dict | None, tool: str, mode: str, points: list, editor_state: dict | None,
                 evt: Any, request: Any) -> Screen:
        index = getattr(evt, "index", None)
        if not state or not isinstance(index, (list, tuple)) or len(index) != 2:
            return Screen(status=views.status_html("click on the frame image to set a tip or a point", "error"))
        x, y = float(index[0]), float(index[1])
        label = POINT_MODES.get(mode)
        if label is None:
            return self.save_tip(request, state, tool, editor_state, (x, y), tool=tool, version=None, points=points)
        user = self.user(request)
        view = self.view(user, state["video_id"], state["frame_index"])
        h, w = view.size_hw
        if not (0 <= x < w and 0 <= y < h):
            return Screen(status=views.status_html(f"the click at ({x:.0f}, {y:.0f}) is outside the {w}x{h} frame", "error"))
        points = list(points or []) + [[x, y, label]]
        n_pos = sum(1 for p in points if p[2])
        msg = f"{len(points)} point{'s' if len(points) != 1 else ''} ({n_pos} +, {len(points) - n_pos} −): press Refine (f) to apply"
        screen = self.render(user, view, tool, editor_state, message=msg, kind="info", points=points, editor=False)
        return screen

    def save_tip(self, request: Any, state: dict | None, shown_tool: str, editor_state: dict | None,
                 tip_xy: tuple[float, float], *, tool: str, version: int | None, points: list | None = None) -> Screen:
        """Set ``tool``'s tip on the frame ``state`` names (``version``: the page's, by default)."""
        x, y = float(tip_xy[0]), float(tip_xy[1])
        st = state or {}
        pending = {"kind": "tip", "video_id": st.get("video_id"), "frame_index": st.get("frame_index"), "tool": tool,
                   "version": version if version is not None else (st.get("versions") or {}).get(tool),
                   "tip_xy": [x, y], "what": f"Your {tool} tip at ({x:.0f}, {y:.0f})"}
        return self.edit(request, state, shown_tool, editor_state, points=points, pending=pending, retry=SAVE_AGAIN,
                         fn=lambda u, st: actions.set_tip(self.store, u, st["video_id"], st["frame_index"], tool,
                                                          pending["version"], (x, y)))

    def on_save(self, value: Any, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        """Save again what a full disk or a read-only database left unsaved.

        A tip kept in the editor state is saved on its own frame (with the version it was set
        on, so a change made meanwhile is a conflict); on the Paint tab the editor's current
        mask is saved as a stroke would be. Anything else was saved as it was made.
        """
        self.user(request)  # only a logged-in user learns what waits
        pending = (editor_state or {}).get("pending")
        if pending and pending.get("kind") == "tip":
            if not state or (state.get("video_id"), state.get("frame_index")) != (pending["video_id"], pending["frame_index"]):
                state = {**(state or {}), "video_id": pending["video_id"], "frame_index": pending["frame_index"]}
            return self.save_tip(request, state, tool, editor_state, tuple(pending["tip_xy"]), tool=pending["tool"],
                                 version=int(pending["version"]))
        if (editor_state or {}).get("active") and value and value.get("background") is not None:
            return self.on_paint(value, state, tool, editor_state, request)
        return Screen(status=views.status_html("nothing waits to be saved: every change is saved as you make it", "info"))

    def on_refine(self, state: dict | None, tool: str, points: list, editor_state: dict | None, request: Any) -> Screen:
        if not points:
            return Screen(status=views.status_html("add + or − points on the frame first (Review tab)", "error"))
        pts = [(float(x), float(y), int(lab)) for x, y, lab in points]
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: actions.refine_with_points(
            self.store, u, st["video_id"], st["frame_index"], tool, st["versions"][tool], pts, refiner=self.segmenter()))

    def on_clear_points(self, state: dict | None, tool: str, points: list | None, editor_state: dict | None,
                        request: Any) -> Screen:
        if not state:
            return Screen()
        user = self.user(request)
        if not points:  # nothing to clear: leave the frame alone (an Esc must not redraw an older frame)
            return Screen(status=views.status_html("no points to clear", "info"))
        view = self.view(user, state["video_id"], state["frame_index"])
        return self.render(user, view, tool, editor_state, message="points cleared", kind="info", editor=False)

    def on_status(self, state: dict | None, tool: str, editor_state: dict | None, status: str, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, light=True, fn=lambda u, st: actions.set_status(
            self.store, u, st["video_id"], st["frame_index"], tool, st["versions"][tool], status))

    def on_absent(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: actions.mark_absent(
            self.store, u, st["video_id"], st["frame_index"], tool, st["versions"][tool]))

    def on_clear_tip(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: actions.set_tip(
            self.store, u, st["video_id"], st["frame_index"], tool, st["versions"][tool], None))

    def on_frame_status(self, state: dict | None, tool: str, editor_state: dict | None, status: str, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, light=True, fn=lambda u, st: actions.set_frame_status(
            self.store, u, st["video_id"], st["frame_index"], st["versions"], status))

    def on_swap(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: actions.swap_tools(
            self.store, u, st["video_id"], st["frame_index"], st["versions"]))

    def on_undo(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: history.undo(
            self.store, u, st["video_id"], st["frame_index"], st["versions"]))

    def on_redo(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: history.redo(
            self.store, u, st["video_id"], st["frame_index"], st["versions"]))

    def on_propagate(self, state: dict | None, tool: str, editor_state: dict | None, n_frames: Any, request: Any) -> Screen:
        from labeltool.curate.propagation import propagate

        def _run(u: SessionUser, st: dict) -> actions.EditResult:
            seg = self.segmenter()
            res = propagate(self.store, u, st["video_id"], st["frame_index"], tool, int(n_frames or 0),
                            segmenter=getattr(seg, "segmenter", None))
            return actions.EditResult(records={}, changed=True, message=res.message)

        return self.edit(request, state, tool, editor_state, fn=_run, reload_editor=False)

    def on_paint(self, value: Any, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        """A brush or eraser stroke: save the painted layer to the frame it was painted on."""
        user = self.user(request)
        if not value or value.get("background") is None or not state:
            return Screen()
        sig = image_signature(value["background"])
        entry = next((e for e in (editor_state or {}).get("entries", []) if e["sig"] == sig), None)
        if entry is None:
            return Screen(status=views.status_html(
                "this stroke could not be matched to a frame and was not saved; reload the page and paint again", "error"))
        is_current = entry["frame_id"] == state.get("frame_id")
        expected = state["versions"][entry["tool"]] if is_current and entry["tool"] == tool else entry["version"]
        try:
            mask = editor_layers_to_mask(value, (int(value["background"].shape[0]), int(value["background"].shape[1])))
            result = actions.save_mask(self.store, user, entry["video_id"], entry["frame_index"], entry["tool"], expected, mask)
        except LayerError as exc:
            return Screen(status=views.status_html(str(exc), "error"))
        except EditConflict as exc:
            return Screen(status=views.status_html(
                conflict_message(exc, what="Stroke") + " Press v then b to paint on it.", "error"))
        except StoreError as exc:
            return Screen(status=views.status_html(str(exc), "error"))
        except DBAPIError as exc:  # the editor keeps the painted layer: Save sends it again
            fault = storage_fault(exc)
            if fault is None:
                raise
            return Screen(status=views.status_html(fault_message(
                fault, SAVE_AGAIN, kept=f"Your painted {entry['tool']} mask (frame {entry['frame_index']})"), "error"))
        if not result.changed:
            return Screen()
        est = dict(editor_state)
        est["entries"] = [dict(e, version=result.records[e["tool"]].version) if e["sig"] == sig else e for e in est["entries"]]
        if not is_current:
            return Screen(editor_state=est, status=views.status_html(
                f"saved your stroke on frame {entry['frame_index']} ({entry['tool']} v{result.records[entry['tool']].version})"))
        view = self.view(user, state["video_id"], state["frame_index"])
        screen = self.render(user, view, tool, est, message=result.message, warnings=result.warnings, editor=False, queue=True)
        screen.editor_state = est
        return screen


__all__ = ["POINT_MODES", "Screen", "UiConfig", "UiHandlers"]
