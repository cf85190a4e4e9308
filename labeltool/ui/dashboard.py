"""The lead's dashboard tab: progress, throughput, label quality, agreement, effort and models, with CSVs.

``build_dashboard(store)`` is called by the app inside ``with gr.Tab("Dashboard"):``. It adds
the components and one callback, :func:`dashboard_outputs`, run when the tab is selected and
by its Refresh button. The callback first checks, on the server, that the request belongs
to a logged-in lead (:func:`labeltool.ui.auth.require_user`), so hiding the tab from other
roles is a convenience, not the protection. Figures come from
:func:`labeltool.review.build_report`, the same report as ``labeltool progress --json``.
"""

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from labeltool.review import build_report, report_table, save_report_csv
from labeltool.store import Store
from labeltool.ui.gold_view import build_gold_section

LEAD_ONLY = ("lead",)
API_NAME = "dashboard_refresh"
CSV_ROOT = Path(tempfile.gettempdir()) / "labeltool-dashboard"
CSV_MAX_AGE_S = 3600.0

# table shown -> (report table, columns shown)
SHOWN: dict[str, tuple[str, list[str]]] = {
    "videos": ("videos", ["video", "stratum", "split", "assigned", "frames", "frames_done", "labels", "to_do",
                          "corrected", "accepted", "rejected", "absent", "done_pct"]),
    "residents": ("residents", ["resident", "videos", "assigned_labels", "to_do", "corrected", "accepted",
                                "rejected", "absent", "active_hours", "frames_per_hour"]),
    "throughput": ("throughput", ["user", "hour", "frames", "edits"]),
    "quality_by_video": ("quality_by_video", []),
    "quality_by_stratum": ("quality_by_stratum", []),
    "quality_by_proposer": ("quality_by_proposer", []),
    "quality_by_resident": ("quality_by_resident", []),
    "agreement_by_pair": ("agreement_by_pair", []),
    "agreement_by_video": ("agreement_by_video", []),
    "effort_by_proposer": ("effort_by_proposer", []),
    "effort_by_resident": ("effort_by_resident", []),
    "effort_by_video": ("effort_by_video", []),
    "effort_by_model": ("effort_by_model", []),
    "models": ("models", []),
}
CHARTS = ("progress", "throughput", "corrections", "effort", "models")  # images, in output order


def totals_markdown(report: dict[str, Any]) -> str:
    t = report["totals"]
    lines = [
        f"**{t['done_pct']}% done** — {t['videos']} videos, {t['frames_done']} / {t['frames']} frames done, "
        f"{t['labels']} labels: {t['to_do']} to do ({t['corrected']} corrected, not yet accepted), "
        f"{t['accepted']} accepted, {t['rejected']} rejected, {t['absent']} absent"
    ]
    e = (report.get("effort") or {}).get("overall")
    if e:
        e = e[0]
        lines.append(
            f"**Effort** ({e['accepted']} accepted labels, {e['frames_done']} finished frames): "
            f"{e['edits_per_label']} edits per accepted label, {e['active_s_per_frame']} active s per finished frame, "
            f"{e['unmodified_pct'] if e['unmodified_pct'] is not None else '-'}% of proposals accepted unmodified"
        )
    q = report["quality"]["overall"]
    if q:
        q = q[0]
        lines.append(
            f"**Corrections** (first proposal vs human, {q['n']} labels): mean IoU {q['mean_iou']}, "
            f"median IoU {q['median_iou']}, mean tip displacement {q['mean_tip_px']} px, "
            f"unchanged {q['unchanged_pct']}%"
        )
    a = report["agreement"]["overall"]
    if a:
        a = a[0]
        lines.append(
            f"**Agreement** (lane 0 vs lane 1, {a['n']} labels): mean IoU {a['mean_iou']}, "
            f"mean tip distance {a['mean_tip_px']} px"
        )
    return "\n\n".join(lines)


def _frame(rows: list[dict], columns: list[str]):  # pandas.DataFrame
    import pandas as pd

    cols = columns or (list(rows[0]) if rows else [])
    return pd.DataFrame([[r.get(c) for c in cols] for r in rows], columns=cols)


def _png_to_rgb(data: bytes) -> Any:
    from labeltool.images import bytes_to_rgb

    return bytes_to_rgb(data)


def _csv_dir() -> Path:
    CSV_ROOT.mkdir(parents=True, exist_ok=True)
    now = time.time()
    for old in CSV_ROOT.iterdir():
        if old.is_dir() and now - old.stat().st_mtime > CSV_MAX_AGE_S:
            shutil.rmtree(old, ignore_errors=True)
    return Path(tempfile.mkdtemp(prefix="report-", dir=CSV_ROOT))


def dashboard_outputs(store: Store, request: Any) -> tuple:
    """Everything the tab shows, for a lead's request (raises ``gr.Error`` for anyone else)."""
    from labeltool.review.charts import figure_to_png, report_figures
    from labeltool.ui.auth import require_user

    require_user(request, store, roles=LEAD_ONLY)
    report = build_report(store)
    paths = {p.stem: str(p) for p in save_report_csv(report, _csv_dir())}
    figures = {name: _png_to_rgb(figure_to_png(fig)) for name, fig in report_figures(report).items()}
    tables = [_frame(report_table(report, table), cols) for table, cols in SHOWN.values()]
    downloads = [paths[name] for name in SHOWN]
    return (totals_markdown(report), *(figures[c] for c in CHARTS), *tables, *downloads, list(paths.values()))


def build_dashboard(store: Store, *, tab: Any = None) -> None:
    """Add the dashboard components to the current Gradio block (a lead-only tab)."""
    import gradio as gr
    from gradio.context import Context

    tab = tab if tab is not None else (Context.block if isinstance(Context.block, gr.Tab) else None)
    with gr.Row():
        gr.Markdown("### Annotation progress and label quality")
        refresh = gr.Button("Refresh", size="sm", scale=0, elem_id="dashboard-refresh")
    totals = gr.Markdown(elem_id="dashboard-totals")
    progress_img = gr.Image(label="Progress per video", interactive=False, elem_id="dashboard-progress-chart")
    tables: dict[str, Any] = {}
    buttons: dict[str, Any] = {}

    def table(name: str, label: str) -> None:
        tables[name] = gr.Dataframe(label=label, interactive=False, wrap=True, elem_id=f"dashboard-{name}")
        buttons[name] = gr.DownloadButton(f"{name}.csv", size="sm", elem_id=f"dashboard-{name}-csv")

    with gr.Tabs():
        with gr.Tab("Progress"):
            table("videos", "Videos (labels = frame × tool)")
            table("residents", "Residents")
        with gr.Tab("Throughput"):
            throughput_img = gr.Image(label="Frames changed per hour", interactive=False, elem_id="dashboard-throughput-chart")
            table("throughput", "Per user and hour")
        with gr.Tab("Corrections"):
            corrections_img = gr.Image(label="How far people moved the zero-shot labels", interactive=False,
                                       elem_id="dashboard-corrections-chart")
            for group in ("video", "stratum", "proposer", "resident"):
                table(f"quality_by_{group}", f"Corrections by {group}")
        with gr.Tab("Agreement"):
            table("agreement_by_pair", "Inter-annotator agreement by pair")
            table("agreement_by_video", "Inter-annotator agreement by video")
        with gr.Tab("Effort"):
            effort_img = gr.Image(label="Effort per proposer (scratch: drawn without a proposal)", interactive=False,
                                  elem_id="dashboard-effort-chart")
            table("effort_by_proposer", "Effort by proposer")
            table("effort_by_resident", "Effort by resident")
            table("effort_by_video", "Effort by video")
        with gr.Tab("Models"):
            models_img = gr.Image(label="Models: held-out score and the work their proposals left", interactive=False,
                                  elem_id="dashboard-models-chart")
            table("models", "Registered models (labeltool train)")
            table("effort_by_model", "Effort by model")
        with gr.Tab("Gold", id="dashboard-gold-tab") as gold_tab:  # residents scored against gold frames
            build_gold_section(store, [gold_tab.select, refresh.click])
    with gr.Accordion("All tables as CSV", open=False):
        all_csv = gr.File(label="All tables (CSV)", file_count="multiple", interactive=False, elem_id="dashboard-all-csv")
    outputs = [totals, progress_img, throughput_img, corrections_img, effort_img, models_img,
               *(tables[n] for n in SHOWN), *(buttons[n] for n in SHOWN), all_csv]

    def refresh_dashboard(request: gr.Request):  # the annotation makes Gradio pass the request
        return dashboard_outputs(store, request)

    triggers = [refresh.click] + ([tab.select] if tab is not None else [])
    gr.on(triggers, refresh_dashboard, inputs=None, outputs=outputs, api_name=API_NAME)
