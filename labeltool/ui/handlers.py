"""Gradio event handlers: resolve the user, call :mod:`labeltool.ui.actions`, describe the screen.

Each handler returns a :class:`Screen`; fields left ``None`` are not touched in the browser
(``gr.skip()``), so a refused edit changes nothing on the page but the status line. The
page state the browser holds is only *which* frame is shown and the label versions it
shows; who the user is comes from the session cookie on every call (:func:`require_user`).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, fields
from typing import Any

from labeltool.record import TOOLS
from labeltool.store import Store, StoreError
from labeltool.store.labels import EditConflict
from labeltool.ui import actions, history, views
from labeltool.ui.actions import FrameView
from labeltool.ui.auth import SessionUser, require_user
from labeltool.ui.render import LayerError, editor_layers_to_mask, encode_jpeg, encode_png, image_signature
from labeltool.ui.worklist import done_count, frame_items, next_unfinished, visible_videos

MAX_EDITOR_ENTRIES = 8
POINT_MODES = {"Set tip": None, "Add + point": 1, "Add − point": 0}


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

    def as_tuple(self, names: list[str]) -> tuple:
        import gradio as gr

        return tuple(gr.skip() if getattr(self, n) is None else getattr(self, n) for n in names)


@dataclass
class UiConfig:
    """Server-side options of the correction UI."""

    sam2: str | None = None     # SAM 2 hub id or save_pretrained folder; None = weight-free
    device: str = "auto"
    title: str = "labeltool · correction"


def _state_view(view: FrameView) -> dict[str, Any]:
    return {
        "video_id": view.video_id, "frame_index": view.frame_index, "frame_id": view.frame_id,
        "frame_count": view.frame_count, "versions": view.versions, "lane": view.lane,
        "video_name": view.video_name, "timestamp_s": view.timestamp_s, "source_index": view.source_index,
    }


def _light_view(state: dict, records: dict) -> FrameView:
    """The frame's header data after a status change, without reading pixels or the store."""
    return FrameView(
        video_id=state["video_id"], video_name=state["video_name"], frame_id=state["frame_id"],
        frame_index=state["frame_index"], frame_count=state["frame_count"], timestamp_s=state["timestamp_s"],
        source_index=state["source_index"], lane=state["lane"], meta={}, rgb=None, labels=dict(records),  # type: ignore[arg-type]
    )


def _need_view(state: dict | None) -> dict:
    if not state or "video_id" not in state:
        raise StoreError("no frame is open: pick a video from the queue first")
    return state


class UiHandlers:
    """Event handlers over one store (shared by every browser session)."""

    def __init__(self, store: Store, config: UiConfig | None = None) -> None:
        self.store = store
        self.config = config or UiConfig()
        self._sam2: Any = None
        self._sam2_lock = threading.Lock()
        self.frames = actions.FrameCache(store)
        self.timings: deque[tuple[str, float]] = deque(maxlen=2000)  # (handler, seconds) of recent events

    def view(self, user: SessionUser, video_id: int, index: int, *, prefetch: bool = True) -> FrameView:
        """Load a frame view through the decoded-frame cache; decode the neighbours meanwhile."""
        view = actions.load_view(self.store, user, int(video_id), int(index), frames=self.frames)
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
                        view=_state_view(view))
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
        st = _need_view(state)
        index = min(max(int(st["frame_index"]) + int(delta), 0), int(st["frame_count"]) - 1)
        if index == st["frame_index"]:
            edge = "last" if delta > 0 else "first"
            return Screen(status=views.status_html(f"this is the {edge} frame of the video", "warn"))
        return self._open(request, st["video_id"], index, tool, editor_state, queue=False, meta=False)

    def on_jump(self, state: dict | None, tool: str, editor_state: dict | None, number: Any, request: Any) -> Screen:
        st = _need_view(state)
        try:
            index = int(float(number))
        except (TypeError, ValueError):
            return Screen(status=views.status_html(f"{number!r} is not a frame number; type a whole number", "error"))
        if not 0 <= index < int(st["frame_count"]):
            return Screen(status=views.status_html(
                f"frame {index} does not exist; this video has frames 0..{int(st['frame_count']) - 1}", "error"))
        return self._open(request, st["video_id"], index, tool, editor_state, queue=False)

    def on_next_unfinished(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        st = _need_view(state)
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
        from labeltool.ui.worklist import lane_for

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
             *, points: list | None = None, reload_editor: bool = True, light: bool = False) -> Screen:
        """Run one saving action; conflicts show the stored version, bad input changes nothing."""
        user = self.user(request)
        try:
            st = _need_view(state)
            result = fn(user, st)
        except EditConflict as exc:
            view = self.view(user, state["video_id"], state["frame_index"])
            return self.render(user, view, tool, editor_state, kind="error", queue=True, editor=None,
                               message=conflict_message(exc))
        except StoreError as exc:  # ActionError, AccessDenied, RefineError wrapped: nothing written
            return Screen(status=views.status_html(str(exc), "error"))
        if light and set(result.records) == set(TOOLS):
            view = _light_view(st, result.records)
            screen = self.render(user, view, tool, editor_state, message=result.message, warnings=result.warnings,
                                 light=True)
            done = self.store.read(lambda s: done_count(s, view.video_id, view.lane))
            screen.progress = views.progress_bar(done, view.frame_count)
            return screen
        view = self.view(user, st["video_id"], st["frame_index"], prefetch=False)
        return self.render(user, view, tool, editor_state, message=result.message, warnings=result.warnings,
                           points=points, queue=not light, editor=None if reload_editor else False, light=light,
                           meta=False)

    def on_click(self, state: dict | None, tool: str, mode: str, points: list, editor_state: dict | None,
                 evt: Any, request: Any) -> Screen:
        index = getattr(evt, "index", None)
        if not state or not isinstance(index, (list, tuple)) or len(index) != 2:
            return Screen(status=views.status_html("click on the frame image to set a tip or a point", "error"))
        x, y = float(index[0]), float(index[1])
        label = POINT_MODES.get(mode)
        if label is None:
            return self.edit(request, state, tool, editor_state, points=points, fn=lambda u, st: actions.set_tip(
                self.store, u, st["video_id"], st["frame_index"], tool, st["versions"][tool], (x, y)))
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

    def on_refine(self, state: dict | None, tool: str, points: list, editor_state: dict | None, request: Any) -> Screen:
        if not points:
            return Screen(status=views.status_html("add + or − points on the frame first (Review tab)", "error"))
        pts = [(float(x), float(y), int(lab)) for x, y, lab in points]
        return self.edit(request, state, tool, editor_state, fn=lambda u, st: actions.refine_with_points(
            self.store, u, st["video_id"], st["frame_index"], tool, st["versions"][tool], pts, refiner=self.segmenter()))

    def on_clear_points(self, state: dict | None, tool: str, editor_state: dict | None, request: Any) -> Screen:
        if not state:
            return Screen()
        user = self.user(request)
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
        from labeltool.ui.propagation import propagate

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


def conflict_message(exc: EditConflict, what: str = "Change") -> str:
    cur = exc.current
    who = cur.author or cur.source
    return (
        f"{what} not saved: the {cur.tool} label was changed by {who} meanwhile (now v{cur.version}, "
        f"you edited v{exc.expected_version}). Showing the current version (v{cur.version}); edit again if needed."
    )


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


__all__ = ["POINT_MODES", "Screen", "UiConfig", "UiHandlers"]
