"""The operations the scaling table times on a scale store, each with its peak memory.

Every operation is what a user runs or waits for, called in this process the way the CLI or
the UI calls it: ``labeltool ingest`` (:func:`labeltool.ingest.ingest_path`) of new Knot-Tying
videos, ``propose --proposer classical`` (the store's run resumed: only the new frames),
``sample`` and ``assign`` (a new batch), ``progress --json`` (the CLI), the dashboard refresh
(the lead's callback: cold, the first after the server started, and warm, the next one, whose
unchanged labels' IoUs come from the memo; the CSV files when the lead asks for them), a
resident's page (open, queue, next frame, save: the UI handlers with a real session cookie),
``export yolo|coco`` of every label (``--include-proposed``, labels only) and ``evaluate`` of
the accepted labels with depth from the cache. Peak memory is the process's peak resident set
during the call (Linux ``VmHWM``, reset before it) less what it held before.
"""

from __future__ import annotations

import statistics
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.common import percentile
from bench.scale.builder import PASSWORD, ScaleSpec

COLD_REFRESH = "dashboard refresh, cold (totals, tables)"
WARM_REFRESH = "dashboard refresh, warm (the memo of the last one)"
INGEST_SECONDS = 4.0   # each new Knot-Tying video: 120 source frames (60 stored)
HANDLER_CALLS = 30


def _status_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key):
            return int(line.split()[1])
    return 0


@dataclass
class Measured:
    op: str
    seconds: float                  # the call (or the p95 of a handler's calls)
    peak_mb: float
    extra: dict[str, Any] = field(default_factory=dict)


def measured(op: str, fn: Callable[[], Any]) -> tuple[Measured, Any]:
    """Run ``fn`` once: wall time, CPU time of this process (all its threads) and peak RSS
    above the RSS before."""
    import gc

    gc.collect()
    before = _status_kb("VmRSS:")
    try:
        Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current RSS
    except OSError:
        pass
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = max(0, _status_kb("VmHWM:") - before) / 1024
    return Measured(op, seconds, round(peak, 1), {"cpu_s": round(cpu, 3)}), out


def repeated(op: str, fn: Callable[[], Any], repeat: int = 3) -> Measured:
    """Median of ``repeat`` calls after one warm-up; the largest peak memory."""
    fn()
    runs = [measured(op, fn)[0] for _ in range(repeat)]
    m = Measured(op, statistics.median(r.seconds for r in runs), max(r.peak_mb for r in runs))
    m.extra["runs_s"] = [round(r.seconds, 4) for r in runs]
    m.extra["cpu_s"] = statistics.median(r.extra["cpu_s"] for r in runs)
    return m


# -- the lead and a resident ------------------------------------------------------------------
def request_for(store, user: str) -> Any:
    """A ``gr.Request`` carrying a fresh session cookie of ``user``, as the browser sends it."""
    import gradio as gr
    from starlette.requests import Request

    from labeltool.curate import login
    from labeltool.ui.auth import SESSION_COOKIE

    token, _ = login.login(store, user, PASSWORD)
    return gr.Request(request=Request({"type": "http", "headers": [(b"cookie", f"{SESSION_COOKIE}={token}".encode())]}))


def busiest_resident(store) -> str:
    """The resident holding the most frames in lane 0 (the longest queue)."""
    from sqlalchemy import func, select

    from labeltool.store.models import Assignment, User, Video

    row = store.read(lambda s: s.execute(
        select(User.name).join(Assignment, Assignment.user_id == User.id).join(Video, Video.id == Assignment.video_id)
        .where(Assignment.lane == 0, Assignment.active.is_(True)).group_by(User.name)
        .order_by(func.sum(Video.frame_count).desc(), User.name).limit(1)).first())
    return row[0]


def handler_ops(store) -> list[Measured]:
    """A resident's page: open (video picker, queue, first frame), queue refresh, next frame, save."""
    from labeltool.ui.handlers import UiHandlers

    h = UiHandlers(store)
    req = request_for(store, busiest_resident(store))
    out = []

    def timed(op: str, calls: list[Callable[[], Any]]) -> None:
        seconds = []
        rss0 = _status_kb("VmRSS:")
        Path("/proc/self/clear_refs").write_text("5")
        for call in calls:
            t0 = time.perf_counter()
            call()
            seconds.append(time.perf_counter() - t0)
        peak = max(0, _status_kb("VmHWM:") - rss0) / 1024
        out.append(Measured(op, percentile(seconds, 95), round(peak, 1),
                            {"p50_s": percentile(seconds, 50), "calls": len(seconds)}))

    screen = h.on_load("left", None, req)
    page = screen.view
    timed("UI open page (picker, queue, frame) p95", [lambda: h.on_load("left", None, req) for _ in range(8)])
    timed("UI queue refresh p95", [lambda: h.on_queue(page, req) for _ in range(HANDLER_CALLS)])
    state = {"page": page}

    def step(i: int) -> None:
        screen = h.on_step(state["page"], "left", None, +1 if i % 10 < 5 else -1, req)
        state["page"] = screen.view or state["page"]

    timed("UI next frame p95", [lambda i=i: step(i) for i in range(HANDLER_CALLS)])

    def save(i: int) -> None:
        screen = h.on_status(state["page"], "left", None, "accepted" if i % 2 == 0 else "rejected", req)
        state["page"] = screen.view or state["page"]

    timed("UI save (accept/reject) p95", [lambda i=i: save(i) for i in range(HANDLER_CALLS)])
    return out


def lead_ops(store, url: str) -> list[Measured]:
    from click.testing import CliRunner

    from labeltool.cli import cli
    from labeltool.ui.dashboard import dashboard_charts, dashboard_csv, dashboard_outputs, forget_report_memo

    req = request_for(store, "lead")

    def cold() -> Any:  # the first refresh after the server started: no IoU known yet
        forget_report_memo(store)
        return dashboard_outputs(store, req)

    out = [repeated(COLD_REFRESH, cold),
           repeated(WARM_REFRESH, lambda: dashboard_outputs(store, req)),
           repeated("dashboard charts (right after)", lambda: dashboard_charts(store, req)),
           repeated("dashboard CSV files (when asked for)", lambda: dashboard_csv(store, req))]

    def progress() -> int:
        result = CliRunner().invoke(cli, ["--db", url, "progress", "--json"], catch_exceptions=False)
        assert result.exit_code == 0, result.output[-2000:]
        return len(result.output)

    m = repeated("progress --json", progress)
    m.extra["output_mb"] = round(progress() / 1e6, 2)
    out.append(m)
    return out


# -- sample, assign --------------------------------------------------------------------------
def sample_ops(store, spec: ScaleSpec) -> list[Measured]:
    from labeltool.sample import SampleOptions, assign_videos, run_sample

    batch = f"bench-{uuid.uuid4().hex[:8]}"
    options = SampleOptions(n=spec.n_sample, n_val=spec.n_val, seed=1, include_picked=True, batch=batch)
    m_sample, plan = measured("sample", lambda: run_sample(store, options))
    m_sample.extra["picked"] = len(plan.picked)
    m_assign, _ = measured("assign", lambda: store.write(lambda s: assign_videos(s, list(spec.residents), batch=batch)))
    return [m_sample, m_assign]
