"""Annotation effort, measured: a scripted resident in the real browser, from scratch vs assisted.

``python -m bench effort`` (or ``python -m bench.bench_effort``). For each condition a fresh
copy of one store (the JIGSAWS-look synthetic scene, blind seed :data:`SEED`) is served by
``labeltool serve`` in its own process; Debian's chromium logs in as a resident and works
through the same frames **only through the page** (:mod:`bench.effort_page`: keys, clicks on
the Review image, brush and eraser strokes on the editor's canvas, the Propagate button),
deciding each step by the one deterministic policy of :mod:`bench.effort_policy` from the
label the store holds and the ground-truth sidecar (read to decide, never written).

Conditions (the same frames: :data:`RUN` consecutive stored frames from frame :data:`FIRST`
in each of :data:`N_VIDEOS` videos):

- ``scratch``: no proposals; the resident draws every tool.
- ``classical``: the weight-free ``classical`` proposer's labels.
- ``propagation``: classical labels; the first frame of the run is corrected, then each
  present tool is propagated (the page's Propagate button, one action each) to the rest,
  which are then corrected.
- ``learned``: :data:`K_LEARNED` other frames of each video curated (the ground truth
  stands in for a resident's corrections, as in ``bench learn``), ``labeltool train --kind
  learned``, its proposals on the run.

Figures per condition: actions per accepted frame (median, p90), page seconds per accepted
frame (the session's wall time / frames, UI latency and the policy's own thinking
included), the share of tools accepted with no edit, and the final IoU and tip error of
what the store holds. The bench fails if a saved frame is below the policy's thresholds
(IoU >= 0.95, tip within 3 px): effort only counts for a good label. Bar chart:
``artifacts/bench/effort.png``.

Through the page a stroke costs 15-60 s on a loaded 2-core machine, so the default browser
run is small (``classical``, one frame: about 15 minutes here); the same policy simulated
with the brush model (:mod:`bench.effort_sim`) then covers every condition on
:data:`SIM_RUN` frames of :data:`SIM_VIDEOS` videos (the learned condition trains a model:
minutes). Environment: ``BENCH_EFFORT_SEED``, ``BENCH_EFFORT_VIDEOS``, ``BENCH_EFFORT_RUN``,
``BENCH_EFFORT_CONDITIONS`` (through the page; empty: none), ``BENCH_EFFORT_SIM_VIDEOS``,
``BENCH_EFFORT_SIM_RUN``, ``BENCH_EFFORT_SIM_CONDITIONS``, ``BENCH_EFFORT_VERBOSE=1``,
``BENCH_EFFORT_TRAIN_SEEDS`` (simulated ``learned``: one model per seed, figures pooled over
their frames; one model is one draw, and two draws of the same settings differed by two
actions a frame).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import Row, median, percentile
from bench.effort_sim import FrameEffort, simulate_condition

SEED = int(os.environ.get("BENCH_EFFORT_SEED", "9127"))  # blind: development used seed 31
N_VIDEOS = int(os.environ.get("BENCH_EFFORT_VIDEOS", "1"))       # through the page
RUN = int(os.environ.get("BENCH_EFFORT_RUN", "1"))
SIM_VIDEOS = int(os.environ.get("BENCH_EFFORT_SIM_VIDEOS", "2"))  # the same policy, simulated
SIM_RUN = int(os.environ.get("BENCH_EFFORT_SIM_RUN", "6"))
FIRST = 12  # the run starts at this stored frame (the first frames of a synthetic video are easy)
K_LEARNED = 10
DURATION_S = 4.0
ALL_CONDITIONS = ("scratch", "classical", "propagation", "learned")
CONDITIONS = tuple(c for c in os.environ.get("BENCH_EFFORT_CONDITIONS", "classical").split(",") if c)
SIM_CONDITIONS = tuple(c for c in os.environ.get("BENCH_EFFORT_SIM_CONDITIONS", ",".join(ALL_CONDITIONS)).split(",")
                       if c)
# the learned condition trains one model per seed here (a model is one draw: two draws of the same
# settings differed by two actions a frame); figures of several draws are pooled over their frames
TRAIN_SEEDS = tuple(int(x) for x in os.environ.get("BENCH_EFFORT_TRAIN_SEEDS", "0").split(",") if x)
RESIDENT, PASSWORD = "resi", "resident-password-1"
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts" / "bench"
TOOLS = ("left", "right")


# -- the store --------------------------------------------------------------------------------
def build_base(tmp: Path, n_videos: int) -> tuple[Path, Path]:
    """Synthetic data, ingested, with the resident assigned every video; returns (db, data dir)."""
    from labeltool.ingest import ingest_path
    from labeltool.store import Store
    from labeltool.store.assignments import activate
    from labeltool.store.users import add_user
    from labeltool.store.videos import list_videos
    from labeltool.synth import generate_dataset

    data = tmp / "data"
    generate_dataset(data, n_videos=n_videos, seed=SEED, duration_s=DURATION_S, scene="jigsaws", workers=1)
    db = tmp / "base.db"
    store = Store.open(f"sqlite:///{db}")
    try:
        assert ingest_path(store, data).ok

        def users(s):
            uid = add_user(s, RESIDENT, "resident", PASSWORD).id
            for v in list_videos(s):
                activate(s, video_id=v.id, user_id=uid, lane=0)

        store.write(users)
    finally:
        store.close()
    return db, data


def _propose(target, name: str, **options) -> None:
    from labeltool.propose.registry import build_proposer
    from labeltool.propose.runner import run_proposer

    run_proposer(target, build_proposer(name, **options), new_run=True)


def _curate_truth(store, data: Path, skip: set[int]) -> None:
    """Ground truth as accepted labels on K_LEARNED frames per video outside the bench run."""
    from labeltool.store.labels import get_label, save_label
    from labeltool.store.videos import list_videos
    from labeltool.synth import load_ground_truth
    from tests.export.builders import gt_record

    def write(s):
        for v in list_videos(s):
            gt = load_ground_truth(data, v.name)
            pool = [f for f in v.frames if f.index not in skip]
            for j in np.linspace(0, len(pool) - 1, K_LEARNED).round().astype(int):
                fr = pool[int(j)]
                for k in range(2):
                    rec = gt_record(gt, fr.source_index, k)
                    cur = get_label(s, fr.id, rec.tool, 0)
                    save_label(s, rec, frame_id=fr.id, expected_version=cur.version if cur else 0, user_id=None,
                               action="accept")

    store.write(write)


def prepare(condition: str, base: Path, data: Path, tmp: Path, run_len: int, train_seed: int = 0) -> Path:
    """A copy of the base store with the condition's proposals (``learned``: a model trained
    with ``train_seed``); returns its path."""
    from labeltool.store import Store

    db = tmp / f"{condition}-{train_seed}.db"
    shutil.copy(base, db)
    store = Store.open(f"sqlite:///{db}")
    try:
        if condition in ("classical", "propagation"):
            _propose(store, "classical")
        elif condition == "learned":
            from labeltool.learn import TrainOptions, train_model

            _curate_truth(store, data, set(range(FIRST, FIRST + run_len)))
            info = train_model(store, TrainOptions(kind="learned", name="bench-learned", seed=train_seed)).model
            _propose(store, "learned", model=info.id, store=store)
        elif condition != "scratch":
            raise ValueError(f"unknown condition {condition!r}; choose from {', '.join(ALL_CONDITIONS)}")
    finally:
        store.close()
    return db


class Server:
    """``labeltool serve`` on a free loopback port, in its own process."""

    def __init__(self, db: Path, log: Path) -> None:
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            self.port = sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = open(log, "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "labeltool.cli", "--db", f"sqlite:///{db}", "serve",
                                      "--port", str(self.port)], stdout=self.log, stderr=subprocess.STDOUT)

    def wait(self, timeout_s: float = 120.0) -> None:
        import urllib.request

        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"labeltool serve exited with {self.proc.returncode}; see {self.log.name}")
            try:
                with urllib.request.urlopen(f"{self.url}/login", timeout=5):
                    return
            except OSError:
                time.sleep(0.2)  # polling a starting server, not a timed wait in a test
        raise RuntimeError(f"labeltool serve did not answer within {timeout_s:.0f} s")

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()


# -- one condition in the browser ---------------------------------------------------------------
def work_condition(condition: str, db: Path, data: Path, browser: Any, tmp: Path) -> tuple[list[FrameEffort], float]:
    """The resident's session on one condition's store; returns per-frame effort and session seconds."""
    from bench.effort_page import VIEWPORT, ResidentPage
    from bench.effort_resident import Resident
    from labeltool.store import Store
    from labeltool.store.videos import list_videos
    from labeltool.synth import load_ground_truth

    store = Store.open(f"sqlite:///{db}")
    server = Server(db, tmp / f"{condition}-serve.log")
    try:
        videos = store.read(lambda s: [(v.name, [(f.index, f.id, f.source_index) for f in v.frames])
                                       for v in list_videos(s)])
        gt = {name: load_ground_truth(data, name) for name, _ in videos}
        server.wait()
        ctx = browser.new_context(viewport=VIEWPORT)
        try:
            page = ResidentPage(ctx.new_page())
            page.login(server.url, RESIDENT, PASSWORD)
            resident = Resident(page, store, gt)
            frames: list[FrameEffort] = []
            t0 = time.perf_counter()
            for name, rows in videos:
                page.open_video(name)
                run = rows[FIRST:FIRST + RUN]
                for j, (index, frame_id, src) in enumerate(run):
                    effort = FrameEffort(name, index)
                    resident.work_frame(name, index, frame_id, src, effort)
                    if condition == "propagation" and j == 0 and len(run) > 1:
                        resident.propagate(name, index, src, len(run) - 1, effort)
                    frames.append(effort)
                    print(f"  {condition} {name} frame {index}: {effort.actions} actions, "
                          f"{effort.seconds:.1f} s", file=sys.stderr, flush=True)
            session_s = time.perf_counter() - t0
            for (name, rows) in videos:
                for (index, frame_id, src) in rows[FIRST:FIRST + RUN]:
                    effort = next(f for f in frames if f.video == name and f.index == index)
                    for j in resident.final(name, frame_id, src):
                        effort.ious.append(j.iou)
                        if j.tip_px is not None:
                            effort.tips.append(j.tip_px)
                        effort.good &= j.good
        finally:
            ctx.close()
    finally:
        server.stop()
        store.close()
    return frames, session_s


def summarise(condition: str, frames: list[FrameEffort], session_s: float) -> dict:
    actions = [f.actions for f in frames]
    return {
        "condition": condition, "frames": len(frames),
        "actions_median": median(actions), "actions_p90": percentile(actions, 90),
        "page_s_per_frame": session_s / len(frames),
        "unmodified_pct": 100.0 * sum(f.unmodified for f in frames) / max(1, sum(f.tools for f in frames)),
        "iou_median": float(np.median([i for f in frames for i in f.ious])),
        "iou_min": float(min(i for f in frames for i in f.ious)),
        "tip_px_median": float(np.median([t for f in frames for t in f.tips])) if any(f.tips for f in frames) else None,
        "tip_px_max": max((t for f in frames for t in f.tips), default=None),
        "bad_frames": [f"{f.video}:{f.index}" for f in frames if not f.good],
    }


def chart(rows: list[dict], path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 2.8), dpi=100, layout="constrained")
    axes = fig.subplots(1, 3)
    names = [r["condition"] for r in rows]
    for ax, key, title, colour in ((axes[0], "actions_median", "actions / accepted frame (median)", "#1565c0"),
                                   (axes[1], "page_s_per_frame", "page s / accepted frame (page runs)", "#ef6c00"),
                                   (axes[2], "unmodified_pct", "% tools accepted with no edit", "#2e7d32")):
        values = [r[key] for r in rows]
        ax.bar(range(len(rows)), values, color=colour)
        for i, v in enumerate(values):
            ax.text(i, v, f"{v:.3g}", ha="center", va="bottom", fontsize=7)
        ax.set_xticks(range(len(rows)), names, rotation=20, ha="right", fontsize=7)
        ax.set_title(title, fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def measure() -> list[dict]:
    from playwright.sync_api import sync_playwright

    from bench.effort_page import launch

    tmp = Path(tempfile.mkdtemp(prefix="bench-effort-"))
    try:
        base, data = build_base(tmp, N_VIDEOS)
        out = []
        with sync_playwright() as pw:
            browser = launch(pw)
            try:
                for condition in CONDITIONS:
                    t0 = time.perf_counter()
                    db = prepare(condition, base, data, tmp, RUN)
                    print(f"{condition}: store ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
                    frames, session_s = work_condition(condition, db, data, browser, tmp)
                    out.append(summarise(condition, frames, session_s))
                    print(f"  {out[-1]}", file=sys.stderr, flush=True)
            finally:
                browser.close()
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _rows(results: list[dict], how: str) -> list[Row]:
    scratch = next((r for r in results if r["condition"] == "scratch"), None)
    rows = []
    for r in results:
        base = scratch["actions_median"] if scratch and r is not scratch else None
        page = "" if r["page_s_per_frame"] is None else f"{r['page_s_per_frame']:.3g} page s/frame; "
        tip = "-" if r["tip_px_median"] is None else f"{r['tip_px_median']:.2f}"
        note = (f"{how}, {r['frames']} frames; p90 {r['actions_p90']:.3g}; {page}{r['unmodified_pct']:.3g}% no edit; "
                f"IoU median {r['iou_median']:.3f} (min {r['iou_min']:.3f}); tip median {tip} px")
        rows.append(Row("effort", f"{r['condition']} actions/accepted frame ({how})", r["actions_median"],
                        "actions", base, "scratch" if base is not None else "", note))
    return rows


def run() -> list[Row]:
    """Through the page (CONDITIONS, RUN frames of N_VIDEOS), then simulated (SIM_*)."""
    page = measure() if CONDITIONS else []
    sim = simulate() if SIM_CONDITIONS else []
    named = [{**r, "condition": f"{r['condition']} (page)"} for r in page] + sim
    path = chart([{**r, "page_s_per_frame": r["page_s_per_frame"] or 0.0} for r in named], ARTIFACTS / "effort.png")
    print(f"chart: {path}", file=sys.stderr)
    bad = {r["condition"]: r["bad_frames"] for r in named if r["bad_frames"]}
    if bad:
        raise AssertionError(f"saved frames below the policy's thresholds (IoU >= 0.95, tip <= 3 px): {bad}")
    return _rows(page, "page") + _rows(sim, "sim")


# -- the same policy, simulated (no browser) -----------------------------------------------------
def simulate() -> list[dict]:
    tmp = Path(tempfile.mkdtemp(prefix="bench-effort-sim-"))
    try:
        base, data = build_base(tmp, SIM_VIDEOS)
        out = []
        for condition in SIM_CONDITIONS:
            pooled: list[FrameEffort] = []
            seeds = TRAIN_SEEDS if condition == "learned" else (0,)
            t0 = time.perf_counter()
            for seed in seeds:
                db = prepare(condition, base, data, tmp, SIM_RUN, seed)
                frames = simulate_condition(condition, db, data, SIM_RUN)
                pooled += frames
                if len(seeds) > 1:
                    print(f"  {condition} train seed {seed}: {summarise(condition, frames, 0.0)}", file=sys.stderr, flush=True)
            name = condition if len(seeds) == 1 else f"{condition} ({len(seeds)} models)"
            out.append({**summarise(name, pooled, 0.0), "page_s_per_frame": None,
                        "seconds": time.perf_counter() - t0})
            print(f"  {out[-1]}", file=sys.stderr, flush=True)
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    from bench.common import format_table

    if "--sim" in sys.argv:
        for r in simulate():
            print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in r.items()})
    else:
        print(format_table(run()))
