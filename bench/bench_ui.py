"""Correction UI latency: next frame and saves, in a real browser and as direct calls.

Builds a small store (one synthetic video, proposals from its ground truth), serves the UI in
this process, and drives Debian's chromium. The in-browser figures are measured inside the
page (``performance.now()`` from the key press or click to the moment the new frame number
and image, or the "saved" status, are on screen). The baseline is the same handler called
directly in this process (store + rendering, no HTTP, no browser).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from bench.common import Row, percentile

N_OPS = 40
PASSWORD = "bench-password-1"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Runs in the page: press a key (or click a pixel), wait until `done()` holds, return ms.
MEASURE_JS = """
async ([kind, arg, n, gap]) => {
  const sleep = (ms) => new Promise(r => setTimeout(r, ms));
  const frameNo = () => document.querySelector('#lt-frameno')?.dataset.frame;
  const img = () => document.querySelector('#lt-overview img');
  const status = () => document.querySelector('#lt-status-box')?.innerText || '';
  const out = [];
  for (let i = 0; i < n; i++) {
    const f0 = frameNo(), src0 = img()?.src, s0 = status();
    let done;
    const t0 = performance.now();
    if (kind === 'key') {
      const key = Array.isArray(arg) ? arg[i % arg.length] : arg;
      document.dispatchEvent(new KeyboardEvent('keydown', {key, bubbles: true, cancelable: true}));
      done = () => frameNo() !== f0 && img() && img().src !== src0 && img().complete && img().naturalWidth > 0;
    } else {
      const key = Array.isArray(arg) ? arg[i % arg.length] : arg;
      document.dispatchEvent(new KeyboardEvent('keydown', {key, bubbles: true, cancelable: true}));
      done = () => status() !== s0 && /saved \\(/.test(status());
    }
    while (!done()) {
      if (kind === 'key' && status() !== s0 && /first|last frame/.test(status()))
        throw new Error('the page refused ' + kind + ' ' + i + ': ' + status());
      if (performance.now() - t0 > 15000)
        throw new Error('timed out waiting for ' + kind + ' ' + i + ' at frame ' + frameNo() + ': ' + status());
      await sleep(1);
    }
    out.push(performance.now() - t0);
    await sleep(gap);
  }
  return out;
}
"""


def _build_store(root: Path):
    """One 4-second synthetic video, ingested, with a resident and GT-made proposals."""
    import cv2
    import numpy as np
    from sqlalchemy import select

    from labeltool.ingest import ingest_path
    from labeltool.record import TOOLS, LabelRecord
    from labeltool.store import Store
    from labeltool.store.labels import apply_proposal
    from labeltool.store.models import Assignment, Frame, Run, Video
    from labeltool.store.users import add_user
    from labeltool.synth import generate_dataset, load_ground_truth

    data = root / "data"
    generate_dataset(data, n_videos=1, seed=3, duration_s=4.0)
    store = Store.open(f"sqlite:///{root / 'bench.db'}")
    ingest_path(store, data)

    def _tx(session) -> None:
        user = add_user(session, "resident1", "resident", PASSWORD)
        run = Run(proposer="bench-fixture", code_version="bench", status="finished", params={})
        session.add(run)
        session.flush()
        for video in session.scalars(select(Video)):
            session.add(Assignment(video_id=video.id, user_id=user.id, lane=0))
            gt = load_ground_truth(data, video.name)
            for fr in session.scalars(select(Frame).where(Frame.video_id == video.id)):
                for ti, tool in enumerate(TOOLS):
                    m = gt.mask(fr.source_index, ti)
                    if m.any():
                        bad = cv2.dilate(m.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
                        tip = tuple(float(v) for v in gt.tip_xy[fr.source_index, ti]) if gt.visible[fr.source_index, ti] else None
                        rec = LabelRecord.from_mask(bad, tool=tool, tip_xy=tip, score=0.8, source="bench-fixture")
                        apply_proposal(session, rec, frame_id=fr.id, run_id=run.id)

    store.write(_tx)
    return store


def _direct(store) -> dict[str, list[float]]:
    """The handlers called in-process (no HTTP, no browser): the baseline."""
    import gradio as gr
    from starlette.requests import Request

    from labeltool.curate import login as auth
    from labeltool.ui.auth import SESSION_COOKIE
    from labeltool.ui.handlers import UiHandlers

    h = UiHandlers(store)
    token, _ = auth.login(store, "resident1", PASSWORD)
    req = gr.Request(request=Request({"type": "http", "headers": [(b"cookie", f"{SESSION_COOKIE}={token}".encode())]}))
    screen = h.on_load("left", None, req)
    state = screen.view
    out: dict[str, list[float]] = {"next": [], "save": []}
    for i in range(N_OPS):
        t0 = time.perf_counter()
        screen = h.on_step(state, "left", None, +1 if i % 10 < 5 else -1, req)
        out["next"].append(time.perf_counter() - t0)
        state = screen.view
    for i in range(N_OPS):
        t0 = time.perf_counter()
        screen = h.on_status(state, "left", None, "accepted" if i % 2 == 0 else "rejected", req)
        out["save"].append(time.perf_counter() - t0)
        state = screen.view
    return out


STEPS = 5
# The page's frame: (video id, frame index, frames in the video), from the timeline's data and the header.
WHERE_JS = """
() => {
  const tl = document.querySelector('.lt-tl-data');
  return [Number(tl.dataset.video), Number(document.querySelector('#lt-frameno').dataset.frame), Number(tl.dataset.n)];
}
"""


def _settle(page) -> None:
    """Wait until the page shows a loaded frame and its timeline (the page's state, not a sleep)."""
    page.wait_for_function("() => { const img = document.querySelector('#lt-overview img');"
                           " return img && img.complete && img.naturalWidth > 0"
                           " && !!document.querySelector('.lt-tl-data')?.dataset.n; }", timeout=60_000)


def _browser(store, *, user: str = "resident1", password: str = PASSWORD) -> dict[str, list[float]]:
    """Next-frame and save round trips measured in the page, for ``user`` (seconds)."""
    from playwright.sync_api import sync_playwright

    from labeltool.ui.server import ServerThread

    with ServerThread(store) as srv, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1600, "height": 1000})
        page.goto(f"{srv.url}/login")
        page.fill("#username", user)
        page.fill("#password", password)
        page.click("#login-submit")
        page.wait_for_selector("#lt-frameno", timeout=60_000)
        _settle(page)
        video, index, count = page.evaluate(WHERE_JS)
        start = max(0, min(index, count - 1 - STEPS))  # room for five steps forward (a short clip opens near its end)
        if count <= STEPS:
            raise RuntimeError(f"video {video} has {count} frames; the next-frame measurement needs more than {STEPS}")
        if start != index:  # the dashboard's deep link: that video at that frame
            page.goto(f"{srv.url}/?video={video}&frame={start}")
            page.wait_for_function(f"() => document.querySelector('#lt-frameno')?.dataset.frame === '{start}'",
                                   timeout=60_000)
            _settle(page)
        page.evaluate("() => document.querySelector('#lt-jump input').blur()")
        keys = ["n"] * STEPS + ["p"] * STEPS
        page.evaluate(MEASURE_JS, ["key", keys, 5, 150])  # warm-up
        nxt = page.evaluate(MEASURE_JS, ["key", keys, N_OPS, 150])
        save = page.evaluate(MEASURE_JS, ["save", ["a", "r"], N_OPS, 150])
        browser.close()
    return {"next": [v / 1000.0 for v in nxt], "save": [v / 1000.0 for v in save]}


FLOOR_JS = """
async (n) => {
  const sleep = (ms) => new Promise(r => setTimeout(r, ms));
  const out = [];
  for (let i = 0; i < n; i++) {
    const s0 = document.querySelector('#out').innerText;
    const t0 = performance.now();
    document.querySelector('#ping').click();
    while (document.querySelector('#out').innerText === s0) await sleep(1);
    out.push(performance.now() - t0);
    await sleep(100);
  }
  return out;
}
"""


def _gradio_floor() -> list[float]:
    """A trivial Gradio event (one HTML output, no store, no auth) in the same browser: the floor."""
    import threading

    import gradio as gr
    import uvicorn
    from fastapi import FastAPI
    from playwright.sync_api import sync_playwright

    count = [0]

    def ping() -> str:
        count[0] += 1
        return f"pong {count[0]}"

    with gr.Blocks(analytics_enabled=False) as blocks:
        out = gr.HTML("-", elem_id="out", js_on_load=None)
        gr.Button("ping", elem_id="ping").click(ping, None, out, show_progress="hidden", queue=False)
    app = gr.mount_gradio_app(FastAPI(), blocks, path="/", footer_links=[], ssr_mode=False)
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector("#ping")
            time.sleep(1.0)
            page.evaluate(FLOOR_JS, 5)
            times = page.evaluate(FLOOR_JS, N_OPS)
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    return [v / 1000.0 for v in times]


def run() -> list[Row]:
    os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"{CHROMIUM} is missing: install Debian's chromium (make sysdeps)")
    with tempfile.TemporaryDirectory(prefix="bench-ui-") as tmp:
        store = _build_store(Path(tmp))
        try:
            direct = _direct(store)
            live = _browser(store)
        finally:
            store.close()
    floor = _gradio_floor()
    ms = lambda xs, q: 1000.0 * percentile(xs, q)  # noqa: E731
    rows = []
    for key, label, target in (("next", "next frame round trip", 150.0), ("save", "save (accept/reject) round trip", 50.0)):
        for q in (50, 95):
            rows.append(Row(
                "ui", f"{label} p{q}, browser", ms(live[key], q), "ms",
                baseline=ms(direct[key], q), baseline_name=f"handler called directly p{q}",
                note=f"{len(live[key])} ops, target p95 <= {target:.0f} ms" if q == 95 else f"{len(live[key])} ops",
            ))
    for q in (50, 95):
        rows.append(Row("ui", f"trivial Gradio event p{q}, browser (floor)", ms(floor, q), "ms",
                        note="one HTML output, no store, no auth: what Gradio itself costs here"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows.append(Row("ui", "machine load average (1 min) during the run", load, "", note=f"{os.cpu_count()} CPUs"))
    return rows


if __name__ == "__main__":
    from bench.common import format_table

    print(format_table(run()))
