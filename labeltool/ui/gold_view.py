"""The dashboard's Gold section: each resident's IoU and tip error against gold frames, over time
(a chart and a table),
and the gold labels they got wrong, each with a link that opens the frame (for a lead).

Its own callback, checked on the server for a lead (:func:`labeltool.ui.auth.require_user`), like
the rest of the dashboard; the figures are :func:`labeltool.review.gold.gold_report`.
"""


import html
from typing import Any

from labeltool.store import Store

API_NAME = "dashboard_gold"


def _cell(v: Any) -> str:
    return "-" if v is None else html.escape(str(v))


def _table(rows: list[dict], columns: list[str], elem_id: str, *, link: bool = False) -> str:
    if not rows:
        return f'<p id="{elem_id}" class="lt-gold-empty">nothing yet</p>'
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns) + ("<th>open</th>" if link else "")
    body = []
    for r in rows:
        cells = "".join(f"<td>{_cell(r.get(c))}</td>" for c in columns)
        if link:
            href = html.escape(r["link"], quote=True)
            cells += f'<td><a class="lt-gold-link" href="{href}" target="_blank">frame {r["frame"]}</a></td>'
        body.append(f"<tr>{cells}</tr>")
    return f'<table id="{elem_id}" class="lt-gold-table"><tr>{head}</tr>{"".join(body)}</table>'


def gold_html(report: dict) -> str:
    """The Gold section as HTML (tables: by resident, over time, wrong labels with links)."""
    from labeltool.review.gold import WRONG_IOU, WRONG_TIP_PX

    return (
        f'<div id="dashboard-gold-summary">{report["gold_frames"]} gold frame(s); a label is wrong below IoU '
        f'{WRONG_IOU} or with its tip more than {WRONG_TIP_PX:.0f} px off</div>'
        "<h4>By resident</h4>"
        + _table(report["by_resident"], ["resident", "n", "mean_iou", "median_iou", "mean_tip_px", "wrong"],
                 "dashboard-gold-residents")
        + "<h4>Over time (UTC day of the label)</h4>"
        + _table(report["over_time"], ["resident", "day", "n", "mean_iou", "mean_tip_px", "wrong"],
                 "dashboard-gold-time")
        + "<h4>Gold labels they got wrong</h4>"
        + _table(report["wrong"], ["resident", "video", "frame", "tool", "status", "iou", "tip_px"],
                 "dashboard-gold-wrong", link=True)
    )


def gold_outputs(store: Store, request: Any) -> tuple[str, Any]:
    """The section (tables, chart over time) for a lead's request (raises ``gr.Error`` for anyone else)."""
    from labeltool.images import bytes_to_rgb
    from labeltool.review.charts import figure_to_png
    from labeltool.review.gold import gold_figure, gold_report
    from labeltool.ui.auth import require_user
    from labeltool.ui.dashboard import LEAD_ONLY

    require_user(request, store, roles=LEAD_ONLY)
    report = gold_report(store)
    return gold_html(report), bytes_to_rgb(figure_to_png(gold_figure(report["over_time"])))


def build_gold_section(store: Store, triggers: list) -> None:
    """Add the Gold section to the current block; it refreshes on ``triggers`` and its own button."""
    import gradio as gr

    refresh = gr.Button("Refresh gold scores", size="sm", elem_id="dashboard-gold-refresh")
    chart = gr.Image(label="Against gold, per day", interactive=False, elem_id="dashboard-gold-chart")
    out = gr.HTML(elem_id="dashboard-gold")

    def refresh_gold(request: gr.Request):  # the annotation makes Gradio pass the request
        return gold_outputs(store, request)

    gr.on([refresh.click, *triggers], refresh_gold, inputs=None, outputs=[out, chart], api_name=API_NAME)
