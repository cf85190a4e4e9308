"""The lead's dashboard tab: progress, throughput, label quality, agreement, effort and models, with CSVs.

``build_dashboard(store)`` is called by the app inside ``with gr.Tab("Dashboard"):``. It adds
the components and three callbacks, each of which first checks, on the server, that the
request belongs to a logged-in lead (:func:`labeltool.ui.auth.require_user`), so hiding the
tab from other roles is a convenience, not the protection. Figures come from
:func:`labeltool.review.build_report`, the same report as ``labeltool progress --json``:

- :func:`dashboard_outputs` (API ``dashboard_refresh``: the tab selected, Refresh): reads the
  report, shows the totals and the tables (the IoUs of labels that did not change since the
  last refresh come from the store's :class:`~labeltool.review.memo.IouMemo`, kept here);
- :func:`dashboard_charts` (chained right after it): draws the five charts from that same
  report, so the numbers are on screen before the pictures are drawn;
- :func:`dashboard_page` (the video filter or the page changed): the per-video tables again
  from that report, without reading the store;
- :func:`dashboard_csv` (API ``dashboard_csv``: *Write the CSV files*): every table of the report
  shown, all rows, written when the lead asks for them (not on every refresh); the per-table
  download buttons appear then.

Tables that grow with the data are filtered and paged (:data:`PAGE_ROWS` rows a page): the
videos and the per-video quality and agreement tables by a text filter (name, stratum,
split, resident) and a page number; throughput shows the newest :data:`THROUGHPUT_ROWS`
hours. Every table's CSV holds all its rows.
"""

import shutil
import tempfile
import threading
import time
import weakref
from collections import OrderedDict
from pathlib import Path
from typing import Any

from labeltool.review import build_report, report_table, save_report_csv
from labeltool.review.memo import IouMemo
from labeltool.store import Store
from labeltool.ui.gold_view import build_gold_section

LEAD_ONLY = ("lead",)
API_NAME = "dashboard_refresh"
CSV_ROOT = Path(tempfile.gettempdir()) / "labeltool-dashboard"
CSV_MAX_AGE_S = 3600.0
PAGE_ROWS = 50
THROUGHPUT_ROWS = 200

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
PER_VIDEO = ("videos", "quality_by_video", "agreement_by_video")  # filtered and paged
FILTERED_ON = ("video", "stratum", "split", "assigned")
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


def shown_rows(report: dict[str, Any], name: str, *, filter_text: str = "", page: int = 1) -> tuple[list[dict], str]:
    """The rows of table ``name`` the dashboard shows, and a line saying which of how many (pure)."""
    rows = report_table(report, SHOWN[name][0])
    if name == "throughput":
        newest = sorted(rows, key=lambda r: r["hour"])[-THROUGHPUT_ROWS:]
        keep = {id(r) for r in newest}
        return [r for r in rows if id(r) in keep], f"the newest {len(newest)} of {len(rows)} hour rows"
    if name not in PER_VIDEO:
        return rows, f"{len(rows)} rows"
    needle = (filter_text or "").strip().lower()
    if needle:
        rows = [r for r in rows if any(needle in str(r.get(k) or "").lower() for k in FILTERED_ON)]
    pages = max(1, -(-len(rows) // PAGE_ROWS))
    page = min(max(int(page or 1), 1), pages)
    first = (page - 1) * PAGE_ROWS
    part = rows[first:first + PAGE_ROWS]
    what = f"rows {first + 1 if part else 0}–{first + len(part)} of {len(rows)}, page {page} of {pages}"
    return part, what + (f" matching {filter_text.strip()!r}" if needle else "")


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


class _Reports:
    """The last report each browser session was shown (for its charts and its paging)."""

    def __init__(self, size: int = 64) -> None:
        self._items: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()
        self.size = size

    def put(self, key: str, report: dict[str, Any]) -> None:
        with self._lock:
            self._items[key] = report
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def get(self, key: str) -> dict[str, Any] | None:
        with self._lock:
            return self._items.get(key)


_REPORTS = _Reports()
_MEMOS: weakref.WeakKeyDictionary[Store, IouMemo] = weakref.WeakKeyDictionary()  # per store, for the server's life
_MEMOS_LOCK = threading.Lock()


def forget_report_memo(store: Store) -> None:
    """Drop ``store``'s memo: the next refresh is cold, as the first one after the server starts."""
    with _MEMOS_LOCK:
        _MEMOS.pop(store, None)


def report_memo(store: Store) -> IouMemo:
    """The IoU memo of ``store`` (one per store object, made on first use)."""
    with _MEMOS_LOCK:
        memo = _MEMOS.get(store)
        if memo is None:
            memo = _MEMOS[store] = IouMemo()
        return memo


def _key(request: Any) -> str:
    return str(getattr(request, "session_hash", None) or id(request))


def _lead(store: Store, request: Any) -> None:
    from labeltool.ui.auth import require_user

    require_user(request, store, roles=LEAD_ONLY)


def _report_for(store: Store, request: Any) -> dict[str, Any]:
    report = _REPORTS.get(_key(request))
    if report is None:
        report = build_report(store, memo=report_memo(store))
        _REPORTS.put(_key(request), report)
    return report


def _per_video(report: dict[str, Any], filter_text: str, page: Any) -> tuple:
    tables, lines = [], []
    for name in PER_VIDEO:
        rows, line = shown_rows(report, name, filter_text=filter_text, page=page)
        tables.append(_frame(rows, SHOWN[name][1]))
        lines.append(line)
    return (f"Videos: {lines[0]}", *tables)


def dashboard_outputs(store: Store, request: Any, filter_text: str = "", page: Any = 1) -> tuple:
    """Totals and tables for a lead's request (raises ``gr.Error`` for anyone else); the CSVs
    are written when asked for (:func:`dashboard_csv`)."""
    _lead(store, request)
    report = build_report(store, memo=report_memo(store))
    _REPORTS.put(_key(request), report)
    shown, lines = {}, {}
    for name, (_table, cols) in SHOWN.items():
        rows, lines[name] = shown_rows(report, name, filter_text=filter_text, page=page)
        shown[name] = _frame(rows, cols)
    return (totals_markdown(report), f"Videos: {lines['videos']}", *shown.values())


def dashboard_csv(store: Store, request: Any) -> tuple[dict[str, str], list[str]]:
    """Every table of the report the lead is shown as a CSV with all its rows: ``(shown table ->
    path, every path)`` (raises ``gr.Error`` for anyone but a lead)."""
    _lead(store, request)
    paths = {p.stem: str(p) for p in save_report_csv(_report_for(store, request), _csv_dir())}
    return {name: paths[name] for name in SHOWN}, list(paths.values())


def dashboard_charts(store: Store, request: Any) -> tuple:
    """The charts (:data:`CHARTS`: progress, throughput, corrections, effort, models) of the report the tables show."""
    from labeltool.review.charts import figure_to_png, report_figures

    _lead(store, request)
    figures = report_figures(_report_for(store, request))
    return tuple(_png_to_rgb(figure_to_png(figures[name])) for name in CHARTS)


def dashboard_page(store: Store, request: Any, filter_text: str = "", page: Any = 1) -> tuple:
    """The per-video tables for another filter or page (the report is not read again)."""
    _lead(store, request)
    return _per_video(_report_for(store, request), filter_text, page)


def build_dashboard(store: Store, *, tab: Any = None) -> None:
    """Add the dashboard components to the current Gradio block (a lead-only tab)."""
    import gradio as gr
    from gradio.context import Context

    tab = tab if tab is not None else (Context.block if isinstance(Context.block, gr.Tab) else None)
    with gr.Row():
        gr.Markdown("### Annotation progress and label quality")
        refresh = gr.Button("Refresh", size="sm", scale=0, elem_id="dashboard-refresh")
    totals = gr.Markdown(elem_id="dashboard-totals")
    with gr.Row():
        video_filter = gr.Textbox(label="Filter videos", placeholder="name, stratum, split or resident",
                                  elem_id="dashboard-filter", scale=3)
        page = gr.Number(value=1, precision=0, minimum=1, label="Page", elem_id="dashboard-page", scale=1)
    pager = gr.Markdown(elem_id="dashboard-pager")
    progress_img = gr.Image(label="Progress per video", interactive=False, elem_id="dashboard-progress-chart")
    tables: dict[str, Any] = {}
    buttons: dict[str, Any] = {}

    def table(name: str, label: str) -> None:
        tables[name] = gr.Dataframe(label=label, interactive=False, wrap=True, elem_id=f"dashboard-{name}",
                                    max_height=520)
        buttons[name] = gr.DownloadButton(f"{name}.csv", size="sm", elem_id=f"dashboard-{name}-csv", visible=False)

    with gr.Tabs():
        with gr.Tab("Progress"):
            table("videos", f"Videos (labels = frame × tool; {PAGE_ROWS} a page)")
            table("residents", "Residents")
        with gr.Tab("Throughput"):
            throughput_img = gr.Image(label="Frames changed per hour (per day or week over longer spans)",
                                      interactive=False, elem_id="dashboard-throughput-chart")
            table("throughput", f"Per user and hour (the newest {THROUGHPUT_ROWS}; the CSV has every hour)")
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
        write_csv = gr.Button("Write the CSV files", size="sm", elem_id="dashboard-csv-write")
        all_csv = gr.File(label="All tables (CSV)", file_count="multiple", interactive=False, elem_id="dashboard-all-csv")
    files = [*(buttons[n] for n in SHOWN), all_csv]
    outputs = [totals, pager, *(tables[n] for n in SHOWN), *files]

    def refresh_dashboard(filter_text: str, page_no: Any, request: gr.Request):  # Gradio passes the request
        hide = (*(gr.update(visible=False) for _n in SHOWN), None)  # CSVs of an older report: written again on ask
        return (*dashboard_outputs(store, request, filter_text, page_no), *hide)

    def charts(request: gr.Request):
        return dashboard_charts(store, request)

    def repage(filter_text: str, page_no: Any, request: gr.Request):
        return dashboard_page(store, request, filter_text, page_no)

    def csv_files(request: gr.Request):
        shown, every = dashboard_csv(store, request)
        return (*(gr.update(value=shown[n], visible=True) for n in SHOWN), every)

    triggers = [refresh.click] + ([tab.select] if tab is not None else [])
    gr.on(triggers, refresh_dashboard, inputs=[video_filter, page], outputs=outputs, api_name=API_NAME).then(
        charts, inputs=None, outputs=[progress_img, throughput_img, corrections_img, effort_img, models_img],
        api_name="dashboard_charts")
    gr.on([video_filter.submit, page.change], repage, inputs=[video_filter, page],
          outputs=[pager, *(tables[n] for n in PER_VIDEO)], api_name="dashboard_page")
    write_csv.click(csv_files, inputs=None, outputs=files, api_name="dashboard_csv")
