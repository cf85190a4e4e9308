"""The Gradio Blocks of the correction UI: layout and event wiring, nothing else.

Every event calls a :class:`~labeltool.ui.handlers.UiHandlers` method, which resolves the
user from the session cookie and returns a :class:`~labeltool.ui.screen.Screen`; this
module only maps screens onto components. It is also the Gradio boundary of the page state:
the ``gr.State`` values hold plain dicts, converted to the typed :mod:`labeltool.ui.state`
dataclasses before a handler runs and back after it (:func:`build_blocks`'s ``wire``). Keyboard shortcuts and styling come from
``static/shortcuts.js`` and ``static/labeltool.css``, read when the app is built.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from labeltool.record import TOOLS
from labeltool.refine.propagate import MIN_CONFIDENCE
from labeltool.store import Store
from labeltool.ui import views
from labeltool.ui.handlers import POINT_MODES, UiConfig, UiHandlers
from labeltool.ui.screen import Screen
from labeltool.ui.state import DEFAULT_OPACITY, EditorState, PageState, points_from_value

STATIC_DIR = Path(__file__).resolve().parents[2] / "static"
SCRIPTS = ("shortcuts.js", "timeline.js", "painter.js")  # loaded into the page head, in this order
EVENT_OPTS: dict[str, Any] = {"show_progress": "hidden", "queue": False}

# Which parts of the page each kind of event may change: fewer outputs, less work in the browser.
OUT_FRAME = ("overview", "header", "status", "view", "points", "editor", "editor_state", "paint_ack")
OUT_OPEN = OUT_FRAME + ("queue", "progress", "timeline", "meta")
OUT_LIGHT = ("header", "status", "view", "progress")  # the queue follows in a chained event
OUT_PAINT = ("overview", "header", "status", "view", "editor", "editor_state", "paint_ack")


def static_text(name: str) -> str:
    path = STATIC_DIR / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing; run labeltool from its checkout (static/ holds the UI assets)")
    return path.read_text(encoding="utf-8")


def page_assets() -> dict[str, Any]:
    """``css``, ``head`` and ``theme`` for ``gr.mount_gradio_app`` (no web fonts, no CDN)."""
    import gradio as gr

    theme = gr.themes.Base(
        primary_hue=gr.themes.colors.blue, secondary_hue=gr.themes.colors.slate, neutral_hue=gr.themes.colors.slate,
        font=["Inter", "Segoe UI", "Helvetica Neue", "Arial", "sans-serif"],
        font_mono=["JetBrains Mono", "Menlo", "Consolas", "monospace"],
        radius_size=gr.themes.sizes.radius_sm, text_size=gr.themes.sizes.text_sm, spacing_size=gr.themes.sizes.spacing_sm,
    )
    scripts = "".join(f"<script>{static_text(name)}</script>" for name in SCRIPTS)
    return {"css": static_text("labeltool.css"), "head": scripts, "theme": theme}


def html(value: str = "", **kwargs: Any) -> Any:
    """A plain ``gr.HTML`` block (no click listener, nothing run on load)."""
    import gradio as gr

    return gr.HTML(value, js_on_load=None, **kwargs)


def _dashboard_builder() -> Callable[[Store], None] | None:
    try:
        from labeltool.ui.dashboard import build_dashboard
    except ImportError:
        return None
    return build_dashboard


def build_blocks(store: Store, config: UiConfig | None = None) -> Any:
    """The whole correction UI as ``gr.Blocks`` (not launched)."""
    import gradio as gr

    h = UiHandlers(store, config)
    if h.config.sam2:
        h.segmenter()  # load now: a wrong --sam2 fails at start-up with a clear message, not on first click
    names = Screen.names()
    with gr.Blocks(title=h.config.title, analytics_enabled=False, fill_width=True, delete_cache=(1800, 3600)) as blocks:
        view_st = gr.State(None)
        points_st = gr.State([])
        editor_st = gr.State(EditorState().to_value())
        with gr.Row(elem_classes="lt-topbar"):
            html('<div class="lt-brand"><span class="lt-logo">◆</span> labeltool <span>tooltip correction</span></div>')
            user_html = html(elem_id="lt-user")
        with gr.Tabs(elem_id="lt-main-tabs"):
            with gr.Tab("Correct", id="correct"):
                with gr.Row(equal_height=False):
                    with gr.Column(scale=1, min_width=250, elem_classes="lt-side"):
                        videos = gr.Dropdown(label="Video", choices=[], elem_id="lt-video", interactive=True)
                        progress = html(elem_id="lt-progress-box")
                        queue = html(elem_id="lt-queue")
                        meta = html(elem_id="lt-meta")
                    with gr.Column(scale=4, min_width=660, elem_classes="lt-center"):
                        header = html(elem_id="lt-header")
                        with gr.Tabs(elem_id="lt-view-tabs"):
                            with gr.Tab("Review", id="review") as review_tab:
                                overview = gr.Image(
                                    label="Frame", show_label=False, interactive=False, type="numpy", format="jpeg",
                                    elem_id="lt-overview", buttons=["fullscreen"], container=False,
                                )
                            with gr.Tab("Paint", id="paint") as paint_tab:
                                # The painter (static/painter.js) draws itself into lt-editor; the server
                                # puts what it loads into lt-paint-src and its answers into lt-paint-ack;
                                # strokes go out through lt-paint-data and lt-paint-send (nothing is uploaded).
                                html('<div class="lt-painter"></div>', elem_id="lt-editor")
                                editor = html(elem_id="lt-paint-src", elem_classes="lt-hidden")
                                paint_ack = html(elem_id="lt-paint-ack", elem_classes="lt-hidden")
                                paint_data = gr.Textbox(show_label=False, container=False, elem_id="lt-paint-data",
                                                        elem_classes="lt-hidden", max_lines=1)
                                paint_send = gr.Button("send stroke", elem_id="lt-paint-send", elem_classes="lt-hidden")
                        # The strip is drawn by static/timeline.js into lt-timeline; lt-timeline-data
                        # carries its cells (replaced by the server, never shown).
                        html('<div class="lt-tl"><canvas class="lt-tl-canvas"></canvas>'
                             '<div class="lt-tl-tip" hidden></div></div>', elem_id="lt-timeline")
                        timeline = html(elem_id="lt-timeline-data")
                        with gr.Row(elem_classes="lt-nav"):
                            prev_btn = gr.Button("◀ Prev (p)", elem_id="lt-prev", size="sm")
                            next_btn = gr.Button("Next (n) ▶", elem_id="lt-next", size="sm", variant="primary")
                            unfinished_btn = gr.Button("Next unfinished (u)", elem_id="lt-next-unfinished", size="sm")
                            jump_box = gr.Number(label="Frame", show_label=False, container=False, precision=0, minimum=0,
                                                 placeholder="frame #", elem_id="lt-jump", scale=0, min_width=90)
                            jump_btn = gr.Button("Go", elem_id="lt-jump-go", size="sm", scale=0, min_width=60)
                            save_btn = gr.Button("Save", elem_id="lt-save", size="sm", scale=0, min_width=70)
                        status = html(views.status_html(), elem_id="lt-status")
                    with gr.Column(scale=1, min_width=250, elem_classes="lt-side"):
                        tool = gr.Radio(list(TOOLS), value="left", label="Tool", elem_id="lt-tool")
                        mode = gr.Radio(list(POINT_MODES), value="Set tip", label="Click on the frame to", elem_id="lt-mode")
                        with gr.Row():
                            refine_btn = gr.Button("Refine (f)", elem_id="lt-refine", size="sm")
                            clear_pts_btn = gr.Button("Clear points", elem_id="lt-clear-points", size="sm")
                        html('<div class="lt-group">This tool</div>')
                        with gr.Row():
                            accept_btn = gr.Button("Accept (a)", elem_id="lt-accept", size="sm", variant="primary")
                            reject_btn = gr.Button("Reject (r)", elem_id="lt-reject", size="sm", variant="stop")
                        with gr.Row():
                            absent_btn = gr.Button("Absent (x)", elem_id="lt-absent", size="sm")
                            occluded_btn = gr.Button("Occluded (o)", elem_id="lt-occluded", size="sm")
                        clear_tip_btn = gr.Button("Clear tip", elem_id="lt-clear-tip", size="sm")
                        html('<div class="lt-group">Whole frame</div>')
                        with gr.Row():
                            accept_frame_btn = gr.Button("Accept frame", elem_id="lt-accept-frame", size="sm", variant="primary")
                            reject_frame_btn = gr.Button("Reject frame", elem_id="lt-reject-frame", size="sm")
                        difficult_btn = gr.Button("Difficult frame (d)", elem_id="lt-difficult", size="sm")
                        swap_btn = gr.Button("Swap left ⇄ right (s)", elem_id="lt-swap", size="sm")
                        with gr.Row():
                            undo_btn = gr.Button("↶ Undo", elem_id="lt-undo", size="sm")
                            redo_btn = gr.Button("↷ Redo", elem_id="lt-redo", size="sm")
                        html('<div class="lt-group">Propagate this tool</div>')
                        with gr.Row():
                            prop_n = gr.Number(value=5, precision=0, minimum=1, maximum=60, label="next N frames",
                                               elem_id="lt-prop-n", min_width=90)
                            prop_min = gr.Number(value=MIN_CONFIDENCE, minimum=0, maximum=1, step=0.05,
                                                 label="stop below confidence", elem_id="lt-prop-min", min_width=90)
                        with gr.Row():
                            prop_btn = gr.Button("Propagate", elem_id="lt-propagate", size="sm")
                            cancel_btn = gr.Button("Cancel", elem_id="lt-propagate-cancel", size="sm")
                        with gr.Group(visible=False, elem_id="lt-lead-tools") as lead_tools:
                            gold_btn = gr.Button("Mark frame gold (lead)", elem_id="lt-mark-gold", size="sm")
                        html('<div class="lt-group">View</div>')
                        opacity = gr.Slider(0, 100, value=round(DEFAULT_OPACITY * 100), step=1, label="Mask opacity %",
                                            elem_id="lt-opacity")
                        contour = gr.Checkbox(value=False, label="Contours only", elem_id="lt-contour")
                        with gr.Accordion("Keyboard shortcuts", open=False):
                            html(views.shortcuts_html())
            build = _dashboard_builder()
            with gr.Tab("Dashboard", id="dashboard", visible=False) as dash_tab:
                if build is not None:
                    build(store)
                else:
                    gr.Markdown("The dashboard is not installed in this build.")

        comps = {"overview": overview, "header": header, "status": status, "view": view_st, "points": points_st,
                 "queue": queue, "progress": progress, "timeline": timeline, "meta": meta, "editor": editor,
                 "editor_state": editor_st, "paint_ack": paint_ack, "videos": videos, "user": user_html, "dashboard": dash_tab,
                 "lead_tools": lead_tools}
        # The Gradio boundary: what the gr.State components hold, as the handlers' typed state.
        typed = {id(view_st): PageState.from_value, id(editor_st): EditorState.from_value,
                 id(points_st): points_from_value}

        def wire(trigger: Any, fn: Callable[..., Screen], inputs: list, outs: tuple[str, ...], *,
                 with_event: bool = False, name: str | None = None, then_queue: bool = False,
                 navigates: bool = False, **opts: Any) -> None:
            """Connect ``trigger`` to a handler that may change only the ``outs`` parts of the page.

            ``navigates``: the event opens another frame; answers of events that started
            before it no longer redraw the frame (:class:`~labeltool.ui.screen.EventOrder`).
            """
            name = name or getattr(fn, "__name__", "event")
            order = [n for n in names if n in outs]
            convert = [typed.get(id(c)) for c in inputs]

            def _call(*args: Any) -> tuple:
                t0 = time.perf_counter()
                session = getattr(args[-1], "session_hash", None)
                ticket = h.order.begin(session, navigates=navigates)
                try:
                    values = [c(a) if c else a for c, a in zip(convert, args)] + list(args[len(convert):])
                    screen = fn(*values)
                    if h.order.superseded(session, ticket):
                        screen = screen.status_only()
                    return screen.as_tuple(order)
                finally:
                    h.timings.append((name, time.perf_counter() - t0))

            # Gradio reads the signature to inject the request (and the click's SelectData).
            _call.__dict__["__signature__"], _call.__annotations__ = _signature(len(inputs), with_event)
            dep = trigger(_call, inputs=inputs, outputs=[comps[n] for n in order], **{**EVENT_OPTS, **opts})
            if then_queue:  # the queue table follows, after the answer to the click is on screen
                dep.then(queue_refresh, inputs=[view_st], outputs=[queue, progress, timeline], **EVENT_OPTS)

        def queue_refresh(state: Any, request: Any) -> tuple:
            return h.on_queue(PageState.from_value(state), request).as_tuple(["queue", "progress", "timeline"])

        queue_refresh.__annotations__ = {"request": gr.Request}  # resolved here, not from a string

        base = [view_st, tool, editor_st]
        with_points = [view_st, tool, points_st, editor_st]
        wire(blocks.load, h.on_load, [tool, editor_st], tuple(names), navigates=True)
        wire(videos.input, h.on_video, [videos, tool, editor_st], OUT_OPEN, api_name="video", navigates=True)
        wire(prev_btn.click, lambda s, t, e, r: h.on_step(s, t, e, -1, r), base, OUT_FRAME, name="prev", navigates=True)
        wire(next_btn.click, lambda s, t, e, r: h.on_step(s, t, e, +1, r), base, OUT_FRAME, name="next", navigates=True)
        wire(unfinished_btn.click, h.on_next_unfinished, base, OUT_FRAME, then_queue=True, navigates=True)
        wire(jump_btn.click, h.on_jump, [*base, jump_box], OUT_FRAME, navigates=True)
        wire(jump_box.submit, h.on_jump, [*base, jump_box], OUT_FRAME, navigates=True)
        wire(tool.input, lambda s, t, p, e, r: h.on_tool(s, t, p, e, r), with_points, OUT_FRAME, name="tool")
        wire(review_tab.select, lambda s, t, e, r: h.on_tab(s, t, e, False, r), base, OUT_FRAME, name="review_tab")
        wire(paint_tab.select, lambda s, t, e, r: h.on_tab(s, t, e, True, r), base, OUT_FRAME, name="paint_tab")
        wire(overview.select, h.on_click, [view_st, tool, mode, points_st, editor_st], OUT_FRAME, with_event=True,
             then_queue=True)
        wire(refine_btn.click, h.on_refine, with_points, OUT_FRAME, show_progress="minimal", then_queue=True)
        wire(clear_pts_btn.click, h.on_clear_points, with_points, OUT_FRAME)
        for btn, status_, name in ((accept_btn, "accepted", "accept"), (reject_btn, "rejected", "reject")):
            wire(btn.click, lambda s, t, e, r, st=status_: h.on_status(s, t, e, st, r), base, OUT_LIGHT, name=name,
                 then_queue=True)
        frame_buttons = ((accept_frame_btn, "accepted", "accept_frame"), (reject_frame_btn, "rejected", "reject_frame"))
        for btn, status_, name in frame_buttons:
            wire(btn.click, lambda s, t, e, r, st=status_: h.on_frame_status(s, t, e, st, r), base, OUT_LIGHT,
                 name=name, then_queue=True)
        for btn, fn in ((absent_btn, h.on_absent), (clear_tip_btn, h.on_clear_tip), (swap_btn, h.on_swap),
                        (undo_btn, h.on_undo), (redo_btn, h.on_redo), (occluded_btn, h.on_occluded)):
            wire(btn.click, fn, base, OUT_FRAME, then_queue=True)
        wire(difficult_btn.click, h.on_difficult, base, OUT_LIGHT, then_queue=True)
        wire(gold_btn.click, h.on_mark_gold, base, ("status",), then_queue=True)
        wire(prop_btn.click, h.on_propagate, [*base, prop_n, prop_min], OUT_FRAME, show_progress="minimal",
             then_queue=True)
        wire(cancel_btn.click, h.on_cancel_propagation, [], ("status",), name="cancel_propagation")
        wire(paint_send.click, h.on_paint, [paint_data, view_st, tool, editor_st], OUT_PAINT, then_queue=True)
        # Edits save as they are made; Save sends again what a full disk or read-only database refused.
        wire(save_btn.click, h.on_save, [paint_data, view_st, tool, editor_st], OUT_FRAME, then_queue=True)
        for control in (opacity.release, contour.input):
            wire(control, h.on_display, [*with_points, opacity, contour], OUT_FRAME, name="display")
    blocks.labeltool_handlers = h  # the bench reads server-side timings from here
    return blocks


def _signature(n_inputs: int, with_event: bool) -> tuple[Any, dict[str, Any]]:
    """``(*inputs, [evt: gr.SelectData], request: gr.Request)`` so Gradio injects the extras."""
    import inspect

    import gradio as gr

    kind = inspect.Parameter.POSITIONAL_OR_KEYWORD
    params = [inspect.Parameter(f"a{i}", kind) for i in range(n_inputs)]
    annotations: dict[str, Any] = {"request": gr.Request}
    if with_event:
        params.append(inspect.Parameter("evt", kind, annotation=gr.SelectData))
        annotations["evt"] = gr.SelectData
    params.append(inspect.Parameter("request", kind, annotation=gr.Request))
    return inspect.Signature(params), annotations
