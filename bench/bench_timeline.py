"""Timeline strip: drawing a 3,000-frame video in the browser, and repainting one cell after a save.

The strip's own script (``static/timeline.js``) in Debian's chromium, on a page holding only the
elements it draws into (the strip 1,200 px wide, as on a 1,600 px window). The cells are what the
server sends (:func:`labeltool.curate.timeline.encode` over 3,000 frame items with mixed states,
shades, marks). Measured inside the page with ``performance.now()``: ``apply`` from the cells to
the last canvas call (a full draw: a new video; a repaint: one changed cell), plus the time to the
next animation frame (the browser putting it on screen). The baseline is building the cells
string in Python for the same 3,000 frames (what the server does after every save).

Also the server side of the queue refresh that follows every save on such a video:
:func:`labeltool.curate.queue.frame_items_for` (the label states and difficulty signals of 3,000
frames × 2 tools, one SQLite store) plus the cells, for a lead and for a resident with gold
frames (whose gold lane is read too).
"""

from __future__ import annotations

import time
from pathlib import Path

from bench.common import Row, percentile

N_FRAMES = 3000
REPEAT = 30
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]
PAGE = """<!doctype html><html><body style="margin:0;width:1600px">
<div id="lt-header"><span id="lt-frameno" data-frame="1500">frame 1500</span></div>
<div id="lt-timeline" style="width:1200px"><div class="lt-tl" style="width:1200px"><canvas class="lt-tl-canvas">
</canvas><div class="lt-tl-tip" hidden></div></div></div><div id="lt-timeline-data"></div></body></html>"""

MEASURE_JS = """
async ([cells, changed, n, repeat]) => {
  const T = window.labeltoolTimeline, raf = () => new Promise(r => requestAnimationFrame(() => r()));
  const full = [], fullShown = [], part = [], partShown = [];
  for (let i = 0; i < repeat; i++) {
    let t0 = performance.now();
    const p = T.apply(cells, n, 'video-' + i, 3);          // a new video: everything is drawn
    full.push(performance.now() - t0);
    await raf(); fullShown.push(performance.now() - t0);
    if (!p.full) throw new Error('expected a full draw');
    t0 = performance.now();
    const q = T.apply(changed, n, 'video-' + i, 3);         // one cell changed: only it is repainted
    part.push(performance.now() - t0);
    await raf(); partShown.push(performance.now() - t0);
    if (q.full || q.frames.length !== 1) throw new Error('expected one repainted cell, got ' + JSON.stringify(q));
    T.apply(cells, n, 'video-' + i, 3);
  }
  return {full, fullShown, part, partShown};
}
"""


def _items(n: int):
    import numpy as np

    from labeltool.curate.queue import FrameItem

    rng = np.random.default_rng(0)
    states = ["proposed", "corrected", "accepted", "absent", "rejected", None]
    out = []
    for i in range(n):
        st = rng.choice(len(states), 2, p=[0.55, 0.1, 0.25, 0.04, 0.03, 0.03])
        out.append(FrameItem(
            index=i, frame_id=i + 1, selected=bool(rng.random() < 0.1), hardness=float(rng.random() ** 2),
            status={"left": states[st[0]], "right": states[st[1]]}, difficult=bool(rng.random() < 0.02),
            occluded=frozenset({"left"}) if rng.random() < 0.03 else frozenset(),
            propagated=bool(rng.random() < 0.1),
        ))
    return out


def _cells(items) -> str:
    from labeltool.curate import timeline

    return timeline.encode(timeline.timeline_cells(items, gold=range(1, len(items) + 1, 37)))


def _long_video_store(root: Path, n: int):
    """A store with one ``n``-frame video (no pixels: the queue reads none), a proposal per tool and
    frame, a resident assigned, 3 % of the frames gold. Rows are written directly (a benchmark fixture)."""
    import numpy as np

    from labeltool.record import TOOLS, LabelRecord
    from labeltool.store import Store
    from labeltool.store.gold import add_gold_frames
    from labeltool.store.labels import apply_proposal
    from labeltool.store.models import Assignment, Frame, Run, Video
    from labeltool.store.users import add_user

    store = Store.open(f"sqlite:///{root / 'long.db'}")
    mask = np.zeros((480, 640), bool)
    mask[200:260, 300:340] = True
    rng = np.random.default_rng(1)

    def _tx(session):
        video = Video(name="Suturing_L001", source_path="-", content_hash="0" * 64, native_fps=30.0, stored_fps=15.0,
                      native_width=640, native_height=480, width=640, height=480, native_frame_count=2 * n,
                      frame_count=n)
        session.add(video)
        session.flush()
        frames = [Frame(video_id=video.id, index=i, source_index=2 * i, timestamp_s=i / 15.0) for i in range(n)]
        session.add_all(frames)
        user = add_user(session, "resident1", "resident", "bench-password-1")
        session.add(Assignment(video_id=video.id, user_id=user.id, lane=0))
        run = Run(proposer="bench-fixture", code_version="bench", status="finished", params={})
        session.add(run)
        session.flush()
        for fr in frames:
            for tool in TOOLS:
                rec = LabelRecord.from_mask(mask, tool=tool, score=float(rng.uniform(0.3, 0.95)), source="bench-fixture",
                                            flags={"iou_prev": float(rng.uniform(0.5, 1.0))})
                apply_proposal(session, rec, frame_id=fr.id, run_id=run.id)
        add_gold_frames(session, [f.id for f in frames[::33]], added_by="bench", source="sample")
        return video.id, user.id

    return store, *store.write(_tx)


def _queue_refresh(n: int) -> dict[str, list[float]]:
    import tempfile

    from labeltool.curate.queue import frame_items_for
    from labeltool.curate.users import SessionUser
    from labeltool.ui.views import timeline_html

    out: dict[str, list[float]] = {"lead": [], "resident": []}
    with tempfile.TemporaryDirectory(prefix="bench-timeline-") as tmp:
        store, vid, uid = _long_video_store(Path(tmp), n)
        who = {"lead": SessionUser(id=10_000, name="lead", role="lead"),
               "resident": SessionUser(id=uid, name="resident1", role="resident")}
        try:
            for _ in range(REPEAT // 3):
                for key, user in who.items():
                    t0 = time.perf_counter()
                    items = store.read(lambda s, u=user: frame_items_for(s, u, vid))
                    timeline_html(items, vid)
                    out[key].append(time.perf_counter() - t0)
        finally:
            store.close()
    return out


def run() -> list[Row]:
    from dataclasses import replace

    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"{CHROMIUM} is missing: install Debian's chromium (make sysdeps)")
    items = _items(N_FRAMES)
    py = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        cells = _cells(items)
        py.append(time.perf_counter() - t0)
    items[1234] = replace(items[1234], status={"left": "accepted", "right": "accepted"})
    changed = _cells(items)
    assert sum(a != b for a, b in zip(cells, changed)) >= 1
    script = Path(__file__).resolve().parents[1] / "static" / "timeline.js"
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1600, "height": 400})
        page.set_content(PAGE)
        page.add_script_tag(path=str(script))
        page.wait_for_function("() => window.labeltoolTimeline")
        page.evaluate(MEASURE_JS, [cells, changed, N_FRAMES, 3])  # warm-up
        got = page.evaluate(MEASURE_JS, [cells, changed, N_FRAMES, REPEAT])
        browser.close()
    base = 1000.0 * percentile(py, 50)
    rows = []
    for key, label in (("full", "draw, full (new video)"), ("fullShown", "draw, full, to the next frame on screen"),
                       ("part", "repaint one changed cell"), ("partShown", "repaint one cell, to the next frame on screen")):
        for q in (50, 95):
            rows.append(Row("timeline", f"{N_FRAMES}-frame strip: {label} p{q}", percentile(got[key], q), "ms",
                            baseline=base if q == 50 else None,
                            baseline_name="cells string built in Python (server) p50" if q == 50 else "",
                            note=f"{REPEAT} runs, target < 50 ms" if key == "full" and q == 95 else f"{REPEAT} runs"))
    refresh = _queue_refresh(N_FRAMES)
    for key in ("lead", "resident"):
        for q in (50, 95):
            rows.append(Row("timeline", f"{N_FRAMES}-frame video: queue refresh on the server ({key}) p{q}",
                            1000.0 * percentile(refresh[key], q), "ms",
                            note="frame items + cells; the resident's gold lane read too" if key == "resident"
                            else "frame items + cells, lane 0"))
    return rows


if __name__ == "__main__":
    from bench.common import format_table

    print(format_table(run()))
