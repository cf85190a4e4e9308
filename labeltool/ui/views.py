"""HTML fragments and images of the correction screen (pure functions of a FrameView, page state, items)."""

from __future__ import annotations

import html
from collections.abc import Iterable
from typing import Any

import numpy as np

from labeltool.curate import timeline
from labeltool.curate.frames import FrameView
from labeltool.curate.queue import FrameItem, VideoItem, queue_order
from labeltool.curate.users import SessionUser
from labeltool.record import NO_SOURCE, TOOLS, LabelRecord, LabelStatus, frame_difficult
from labeltool.ui.render import FILL_ALPHA, TOOL_COLORS, mask_to_layer, overlay_rgb
from labeltool.ui.state import PageState

QUEUE_ROWS = 12
QUEUE_HEADERS = ["frame", "L", "R", "priority"]
STATUS_SHORT = {None: "–", "proposed": "prop", "corrected": "corr", "accepted": "✓", "rejected": "✗", "absent": "abs"}
STATUS_LABEL = {
    None: "no label", "proposed": "proposed", "corrected": "corrected", "accepted": "accepted",
    "rejected": "rejected", "absent": "absent",
}


def esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def overview_image(view: FrameView, tool: str, points: list[list[float]] | None = None, *,
                   opacity: float = FILL_ALPHA, contour: bool = False) -> np.ndarray:
    labels = view.labels
    warn = [t for t in TOOLS if labels[t].flags.get("tip_outside_mask")]
    return overlay_rgb(
        view.rgb,
        {t: labels[t].mask for t in TOOLS},
        {t: labels[t].tip_xy for t in TOOLS},
        active_tool=tool,
        points=[(float(x), float(y), int(lab)) for x, y, lab in (points or [])],
        warn_tools=warn, fill_alpha=opacity, contour_only=contour,
        occluded_tools=[t for t in TOOLS if labels[t].occluded],
    )


def editor_images(view: FrameView, tool: str, *, opacity: float = FILL_ALPHA,
                  contour: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """What the painter shows: the frame with the *other* tool drawn faintly (RGB), and this
    tool's mask as an RGBA image whose alpha is the mask."""
    other = "right" if tool == "left" else "left"
    bg = overlay_rgb(view.rgb, {other: view.labels[other].mask}, {other: view.labels[other].tip_xy}, active_tool=tool,
                     fill_alpha=opacity, contour_only=contour)
    return bg, mask_to_layer(view.labels[tool].mask, tool)


def _chip(tool: str, rec: LabelRecord) -> str:
    status = rec.status.value if rec.version or rec.source != NO_SOURCE else None
    r, g, b = TOOL_COLORS[tool]
    extra = ""
    if rec.flags.get("tip_outside_mask"):
        extra = '<span class="lt-flag" title="the tip is outside the mask">tip off mask</span>'
    if rec.occluded:
        extra += f'<span class="lt-flag lt-flag-info" id="lt-occluded-{tool}">occluded</span>'
    if rec.flags.get("propagated") and rec.status is LabelStatus.PROPOSED:
        conf = rec.flags.get("propagation_confidence")
        conf_txt = f" · confidence {float(conf):.2f}" if isinstance(conf, (int, float)) else ""
        extra += (f'<span class="lt-flag lt-flag-info" id="lt-propagated-{tool}">propagated from '
                  f'{esc(rec.flags.get("propagated_from"))}{conf_txt}</span>')
    src = "" if rec.source == NO_SOURCE else f' · {esc(rec.source)}'
    score = f" · {rec.score:.2f}" if rec.score is not None else ""
    return (
        f'<span class="lt-chip lt-st-{esc(status or "none")}" style="--tool: rgb({r},{g},{b})" id="lt-chip-{tool}">'
        f'<b>{tool.upper()}</b> {esc(STATUS_LABEL[status])}{src}{score} · v{rec.version}</span>{extra}'
    )


def frame_header(page: PageState, labels: dict[str, LabelRecord]) -> str:
    """Video, frame number, time, source frame, lane, and a chip per tool's label."""
    return (
        '<div class="lt-frame-head">'
        f'<span class="lt-video">{esc(page.video_name)}</span>'
        f'<span class="lt-frameno" id="lt-frameno" data-frame="{page.frame_index}">'
        f'frame {page.frame_index} / {page.frame_count - 1}</span>'
        f'<span class="lt-time">{page.timestamp_s:.2f} s</span>'
        f'<span class="lt-native">source frame {page.source_index}</span>'
        + (f'<span class="lt-lane">lane {page.lane}</span>' if page.lane else "")
        + ('<span class="lt-flag lt-flag-difficult" id="lt-frame-difficult" title="left out of 3D metrics and '
           'agreement">difficult</span>' if frame_difficult(labels.values()) else "")
        + '</div><div class="lt-chips">' + "".join(_chip(t, labels[t]) for t in TOOLS) + "</div>"
    )


def meta_html(view: FrameView) -> str:
    m = view.meta
    rows = [
        ("Trial", m.get("trial")), ("Task", m.get("task")), ("Surgeon", m.get("surgeon")),
        ("Skill", {"N": "novice", "I": "intermediate", "E": "expert"}.get(m.get("skill") or "", m.get("skill"))),
        ("GRS", m.get("grs_total")), ("Split", m.get("split")),
        ("Frames", f"{m.get('frames')} at {m.get('fps'):g} fps" if m.get("fps") else m.get("frames")),
        ("Size", "×".join(str(v) for v in m.get("size_wh") or [])),
    ]
    body = "".join(f"<tr><th>{esc(k)}</th><td>{esc(v) if v not in (None, '') else '–'}</td></tr>" for k, v in rows)
    return f'<table class="lt-meta">{body}</table>'


def status_html(message: str = "", kind: str = "ok", warnings: list[str] | None = None) -> str:
    parts = []
    if message:
        parts.append(f'<div class="lt-msg lt-{esc(kind)}" role="status">{esc(message)}</div>')
    for w in warnings or []:
        parts.append(f'<div class="lt-msg lt-warn" role="alert">{esc(w)}</div>')
    return '<div class="lt-status" id="lt-status-box">' + "".join(parts) + "</div>"


def user_html(user: SessionUser) -> str:
    return (
        '<div class="lt-user">'
        f'<span class="lt-user-name" id="lt-user-name">{esc(user.name)}</span>'
        f'<span class="lt-role lt-role-{esc(user.role)}">{esc(user.role)}</span>'
        '<a class="lt-logout" href="/logout">Log out</a></div>'
    )


def queue_rows(items: list[FrameItem]) -> list[list[Any]]:
    """The next unfinished frames in queue order, as table rows."""
    rows = []
    for it in queue_order(items):
        if it.done:
            continue
        priority = ("★ " if it.selected else "") + f"{it.hardness:.2f}"
        rows.append([it.index, STATUS_SHORT[it.status["left"]], STATUS_SHORT[it.status["right"]], priority])
        if len(rows) >= QUEUE_ROWS:
            break
    return rows


def queue_html(items: list[FrameItem]) -> str:
    """The queue as a small table; a click on a row opens that frame (static/shortcuts.js)."""
    rows = queue_rows(items)
    if not rows:
        return '<div class="lt-queue-empty">Every frame of this video is done.</div>'
    head = "".join(f"<th>{esc(h)}</th>" for h in QUEUE_HEADERS)
    body = "".join(
        f'<tr data-frame="{r[0]}" title="open frame {r[0]}">' + "".join(f"<td>{esc(c)}</td>" for c in r) + "</tr>"
        for r in rows
    )
    return ('<div class="lt-queue-title">Queue · next unfinished</div>'
            f'<table class="lt-queue"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>')


def timeline_html(items: list[FrameItem], video_id: int, *, gold: Iterable[int] = ()) -> str:
    """The timeline's data for ``static/timeline.js``: one 4-character cell per frame
    (:mod:`labeltool.curate.timeline`); the browser repaints only the cells that changed."""
    cells = timeline.encode(timeline.timeline_cells(items, gold=gold))
    return (f'<div class="lt-tl-data" data-video="{int(video_id)}" data-n="{len(items)}" '
            f'data-low="{timeline.LOW_SHADE}" data-cells="{esc(cells)}"></div>')


def progress_html(items: list[FrameItem]) -> str:
    return progress_bar(sum(1 for it in items if it.done), len(items))


def progress_bar(done: int, total: int) -> str:
    pct = 100.0 * done / max(total, 1)
    return (
        f'<div class="lt-progress" id="lt-progress" data-done="{done}">'
        f'<div class="lt-bar"><div style="width:{pct:.1f}%"></div></div>'
        f"<span>{done} / {total} frames done</span></div>"
    )


def video_choices(items: list[VideoItem]) -> list[tuple[str, int]]:
    return [(it.label, it.video_id) for it in items]


def shortcuts_html() -> str:
    keys = [
        ("n / p", "next / previous frame"), ("u", "next unfinished"), ("a", "accept tool"),
        ("shift+a", "accept frame"), ("r", "reject tool"), ("x", "tool absent"), ("o", "tool occluded"),
        ("d", "frame difficult"), ("s", "swap left/right"),
        ("1 / 2", "left / right tool"), ("t", "tip mode"), ("+ / -", "positive / negative point"),
        ("f", "refine from points"), ("b / e", "brush / eraser"), ("[ / ]", "brush smaller / larger"),
        ("v", "review view"), ("z / shift+z / 0", "zoom in / out / fit"), ("arrows", "pan when zoomed"),
        ("l / shift+l", "next / previous low-confidence frame"),
        ("ctrl+z", "undo"), ("ctrl+shift+z", "redo"),
    ]
    body = "".join(f"<tr><td><kbd>{esc(k)}</kbd></td><td>{esc(v)}</td></tr>" for k, v in keys)
    return f'<table class="lt-keys">{body}</table>'
