"""The scaling table: every user-facing operation on stores of 1/8, 1/4, 1/2 and the whole
JIGSAWS Suturing set (5, 10, 20 and 39 videos of ~1,800 frames), on SQLite and PostgreSQL.

For each size and engine a scale store is built (or taken from the bench cache,
:mod:`bench.scale.stores`), copied, and measured (:mod:`bench.scale.ops`,
:mod:`bench.scale.data_ops`): time and peak memory of each operation, store size per frame.
The growth exponent of each operation is the least-squares slope of log(time) against
log(frames) over the sizes (1.0 = linear); above 1.1 is flagged. At the largest size the
browser round trips are measured too (``bench/bench_ui.py``'s in-page timing).

``python -m bench scale`` runs every size; ``make bench`` (``python -m bench`` with no area)
runs the quick set, 2 and 5 videos. ``BENCH_SCALE_SIZES=5,39`` and
``BENCH_SCALE_ENGINES=sqlite`` choose others. The machine is shared: every figure is one
run (handlers: p95 of 30 calls; dashboard and progress: median of 3), with the load average
printed. Results also go to ``bench/results/scale.json`` and ``scale.md``.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from bench.common import Row

ALL_SIZES = (5, 10, 20, 39)
QUICK_SIZES = (2, 5)
RESULTS = Path(__file__).resolve().parent / "results"
FLAG = 1.1


def _sizes() -> tuple[int, ...]:
    text = os.environ.get("BENCH_SCALE_SIZES", "")
    if text == "quick":
        return QUICK_SIZES
    return tuple(int(v) for v in text.split(",") if v.strip()) or ALL_SIZES


def _engines() -> tuple[str, ...]:
    text = os.environ.get("BENCH_SCALE_ENGINES", "sqlite,postgresql")
    return tuple(e.strip() for e in text.split(",") if e.strip())


def measure_size(stores, n: int, pool, *, largest: bool) -> dict:
    """Every operation on a copy of the store of ``n`` videos."""
    from bench.scale import data_ops, ops
    from bench.scale.builder import ScaleSpec
    from bench.scale.stores import depth_model_dir
    from labeltool.store import Store

    info = stores.built(n, pool)
    url = stores.work_copy(n)
    work = stores.folder / "work-files"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    store = Store.open(url)
    results: list = []
    try:
        size = stores.sizes(url)
        results += ops.lead_ops(store, url)
        results += ops.handler_ops(store)
        results += data_ops.export_ops(store, work, common_route=stores.engine == "sqlite")
        results.append(data_ops.evaluate_op(store, depth_model_dir()))
        results.append(data_ops.ingest_op(store, pool, n))
        results.append(data_ops.propose_op(store, n * int(ops.INGEST_SECONDS * 15)))
        results += ops.sample_ops(store, ScaleSpec(n))  # a second round: the new, unannotated videos too
        browser = _browser(store) if largest and os.environ.get("BENCH_SCALE_BROWSER", "1") == "1" else None
    finally:
        store.close()
        stores.drop_work()
        shutil.rmtree(work, ignore_errors=True)
    return {"n": n, "frames": info.frames, "build_s": round(info.seconds, 1), "build_steps_s": info.steps_s,
            "rows": info.rows, "bytes": size, "load": round(os.getloadavg()[0], 2), "browser": browser,
            "ops": [{"op": m.op, "seconds": m.seconds, "peak_mb": m.peak_mb, **m.extra} for m in results]}


def _browser(store) -> dict:
    from bench.bench_ui import CHROMIUM, _browser
    from bench.common import percentile
    from bench.scale.builder import PASSWORD
    from bench.scale.ops import busiest_resident

    if not Path(CHROMIUM).exists():
        return {}
    try:
        live = _browser(store, user=busiest_resident(store), password=PASSWORD)
    except Exception as exc:  # e.g. the page's own wait timed out: say so, keep the other figures
        print(f"scale: browser round trips failed: {exc}", file=sys.stderr, flush=True)
        return {"error": str(exc).splitlines()[0]}
    return {f"{k} p{q}_ms": round(1000 * percentile(v, q), 1) for k, v in live.items() for q in (50, 95)}


def exponent(frames: list[int], seconds: list[float]) -> float | None:
    """Least-squares slope of log(seconds) on log(frames)."""
    if len(frames) < 2 or min(seconds) <= 0:
        return None
    return float(np.polyfit(np.log(frames), np.log(seconds), 1)[0])


def summarise(results: dict[str, list[dict]]) -> list[Row]:
    """Rows of the bench table: each op at the largest size with its exponent; PG vs SQLite."""
    rows: list[Row] = []
    largest = {engine: runs[-1] for engine, runs in results.items() if runs}
    for engine, runs in results.items():
        if not runs:
            continue
        frames = [r["frames"] for r in runs]
        last = runs[-1]
        for op in last["ops"]:
            series = [next(o["seconds"] for o in r["ops"] if o["op"] == op["op"]) for r in runs]
            e = exponent(frames, series)
            base = None
            if engine == "postgresql" and "sqlite" in largest:
                base = next((o["seconds"] for o in largest["sqlite"]["ops"] if o["op"] == op["op"]), None)
            note = f"exponent {e:.2f}" + (" (> 1.1)" if e is not None and e > FLAG else "") if e is not None else ""
            note += f"; peak +{op['peak_mb']:.0f} MB"
            rows.append(Row("scale", f"{op['op']}, {engine}, {last['frames']} frames", op["seconds"], "s",
                            baseline=base, baseline_name="SQLite" if base is not None else "", note=note))
        rows.append(Row("scale", f"store per frame, {engine}", last["bytes"]["total"] / last["frames"] / 1024, "KB",
                        note=f"{last['bytes'].get('frame_images', 0) / last['frames'] / 1024:.1f} KB images, "
                             f"{last['bytes'].get('depth_cache', 0) / last['frames'] / 1024:.1f} KB depth cache"))
        for key, value in (last.get("browser") or {}).items():
            if key != "error":
                rows.append(Row("scale", f"browser {key}, {engine}", value, "ms"))
    return rows


def _op(run: dict, name: str) -> dict | None:
    return next((o for o in run["ops"] if o["op"] == name), None)


def _exponents(runs: list[dict], name: str) -> tuple[float | None, float | None]:
    """The growth exponent of an operation's wall time and of its CPU time (``None``: not known)."""
    frames = [r["frames"] for r in runs]
    ops = [_op(r, name) for r in runs]
    if any(o is None for o in ops):
        return None, None
    wall = exponent(frames, [o["seconds"] for o in ops])
    cpu = exponent(frames, [o["cpu_s"] for o in ops]) if all(o.get("cpu_s") for o in ops) else None
    return wall, cpu


def _fmt_s(seconds: float) -> str:
    return f"{seconds * 1000:.0f} ms" if seconds < 1 else f"{seconds:.2f} s"


def _fmt_e(e: float | None) -> str:
    return "-" if e is None else f"{e:.2f}" + (" ⚠" if e > FLAG else "")


def markdown(results: dict[str, list[dict]]) -> str:
    """The scaling table: one row per operation, one column per size (wall time / peak memory,
    CPU seconds of this process in brackets), the exponents of wall and CPU time; the targets."""
    out = []
    for engine, runs in results.items():
        if not runs:
            continue
        head = [f"{r['n']} videos ({r['frames']:,} frames)" for r in runs]
        out.append(f"\n{engine} (load average at the end of each size: "
                   f"{', '.join(str(r['load']) for r in runs)})\n")
        out.append("| operation | " + " | ".join(head) + " | exponent wall | exponent CPU |")
        out.append("|---|" + "---|" * len(runs) + "---|---|")
        for op in runs[-1]["ops"]:
            cells = []
            for r in runs:
                o = _op(r, op["op"])
                cpu = f" ({o['cpu_s']:.2f} s CPU)" if o and o.get("cpu_s") is not None and o["seconds"] >= 1 else ""
                cells.append("-" if o is None else f"{_fmt_s(o['seconds'])}{cpu} / {o['peak_mb']:.0f} MB")
            wall, cpu = _exponents(runs, op["op"])
            out.append(f"| {op['op']} | " + " | ".join(cells) + f" | {_fmt_e(wall)} | {_fmt_e(cpu)} |")
        per_frame = [f"{r['bytes']['total'] / r['frames'] / 1024:.1f} KB" for r in runs]
        out.append("| store size per frame | " + " | ".join(per_frame) + " | | |")
        no_cache = [f"{(r['bytes']['total'] - r['bytes'].get('depth_cache', 0)) / r['frames'] / 1024:.1f} KB"
                    for r in runs]
        out.append("| the same without the depth cache | " + " | ".join(no_cache) + " | | |")
    out += ["", targets_markdown(results)]
    return "\n".join(out) + "\n"


def readme_markdown(results: dict[str, list[dict]]) -> str:
    """README's summary: the largest size of SQLite (wall, CPU) and PostgreSQL (wall, ratio to SQLite at
    the same size), each engine's exponents, then the targets."""
    lite, pg = results.get("sqlite") or [], results.get("postgresql") or []
    if not lite:
        return targets_markdown(results) + "\n"
    last, pg_last = lite[-1], (pg[-1] if pg else None)
    same = next((r for r in lite if pg_last and r["n"] == pg_last["n"]), None)
    head = f"| operation | SQLite, {last['n']} videos ({last['frames']:,} frames): wall (CPU) | exponent wall / CPU |"
    if pg_last:
        head += f" PostgreSQL, {pg_last['n']} videos: wall, vs SQLite | PG exponent wall / CPU |"
    out = [head, "|---|---|---|" + ("---|---|" if pg_last else "")]
    for op in last["ops"]:
        o = op
        cpu = f" ({o['cpu_s']:.2f} s)" if o.get("cpu_s") is not None and o["seconds"] >= 1 else ""
        wall, cpu_e = _exponents(lite, op["op"])
        row = f"| {op['op']} | {_fmt_s(o['seconds'])}{cpu} | {_fmt_e(wall)} / {_fmt_e(cpu_e)} |"
        if pg_last:
            p_op, base = _op(pg_last, op["op"]), _op(same, op["op"]) if same else None
            ratio = f", {p_op['seconds'] / base['seconds']:.2f}×" if p_op and base and base["seconds"] > 0 else ""
            pw, pc = _exponents(pg, op["op"])
            row += (f" {_fmt_s(p_op['seconds'])}{ratio} | {_fmt_e(pw)} / {_fmt_e(pc)} |" if p_op else " - | - |")
        out.append(row)
    return "\n".join(out) + "\n\n" + targets_markdown(results) + "\n"


def targets(results: dict[str, list[dict]]) -> list[tuple[str, str, str, str]]:
    """``(target, engine, figure at the largest size, met?)`` of each target of the issue."""
    from bench.scale.ops import COLD_REFRESH, WARM_REFRESH

    rows: list[tuple[str, str, str, str]] = []

    def add(target: str, engine: str, figure: str, ok: bool | None) -> None:
        rows.append((target, engine, figure, "-" if ok is None else ("met" if ok else "**not met**")))

    for engine, runs in results.items():
        if not runs:
            continue
        last = runs[-1]
        sec = lambda name, last=last: (_op(last, name) or {}).get("seconds")  # noqa: E731
        refresh, charts = sec(COLD_REFRESH), sec("dashboard charts (right after)")
        warm = sec(WARM_REFRESH)
        if refresh is not None:
            add("dashboard refresh ≤ 1 s (tables; charts follow)", engine,
                f"cold {_fmt_s(refresh)}, warm {_fmt_s(warm or 0)} (+ charts {_fmt_s(charts or 0)})", refresh <= 1.0)
        for name, limit, label in (("UI next frame p95", 0.030, "next-frame handler p95 ≤ 30 ms"),
                                   ("progress --json", 2.0, "progress --json ≤ 2 s"), ("sample", 5.0, "sample ≤ 5 s")):
            if sec(name) is not None:
                add(label, engine, _fmt_s(sec(name)), sec(name) <= limit)
        browser = last.get("browser") or {}
        for key, limit, label in (("next p95_ms", 150, "browser next frame p95 ≤ 150 ms"),
                                  ("save p95_ms", 50, "browser save p95 ≤ 50 ms")):
            if key in browser:
                add(label, engine, f"{browser[key]:.0f} ms", browser[key] <= limit)
        yolo = _op(last, "export yolo")
        if yolo and "vs_common_route" in yolo:
            add("export ≥ 1.5× the common route's instances/s, fidelity kept", engine,
                f"{yolo['instances']:,} instances: {yolo['vs_common_route']:.2f}× wall, "
                f"{yolo['vs_common_route_cpu']:.2f}× CPU; min IoU {yolo['min_iou']}",
                yolo["vs_common_route_cpu"] >= 1.5 and yolo["min_iou"] >= 0.99)
        ingest = _op(last, "ingest")
        if ingest:
            add("ingest ≥ 0.85× raw decode+resize", engine, f"{ingest['ratio_vs_raw']:.2f}×",
                ingest["ratio_vs_raw"] >= 0.85)
        kb = last["bytes"]["total"] / last["frames"] / 1024
        kb_nc = (last["bytes"]["total"] - last["bytes"].get("depth_cache", 0)) / last["frames"] / 1024
        add("store ≤ 60 KB per frame with images", engine, f"{kb:.1f} KB ({kb_nc:.1f} KB without the depth cache)",
            kb <= 60)
    if results.get("postgresql") and results.get("sqlite"):
        pg = results["postgresql"][-1]
        lite = next((r for r in results["sqlite"] if r["n"] == pg["n"]), None)
        if lite is not None:
            worst = max(((o["seconds"] / b["seconds"], o["op"]) for o in pg["ops"]
                         if (b := _op(lite, o["op"])) and b["seconds"] > 0), default=None)
            cpu = max(((o["cpu_s"] / b["cpu_s"], o["op"]) for o in pg["ops"]
                       if (b := _op(lite, o["op"])) and b.get("cpu_s") and o.get("cpu_s") and b["seconds"] >= 1),
                      default=None)
            if worst:
                note = f"; the client's CPU time at most {cpu[0]:.2f}× ({cpu[1]}) for calls of 1 s or more" if cpu else ""
                add("PostgreSQL within 1.5× SQLite for every row", f"{pg['n']} videos",
                    f"wall: worst {worst[0]:.2f}× ({worst[1]}), load {pg['load']} against {lite['load']}{note}",
                    worst[0] <= 1.5)
    return rows


def targets_markdown(results: dict[str, list[dict]]) -> str:
    lines = ["| target | engine | figure at the largest size | |", "|---|---|---|---|"]
    lines += [f"| {t} | {e} | {f} | {ok} |" for t, e, f, ok in targets(results)]
    return "\n".join(lines)


def run() -> list[Row]:
    from bench.scale.pg import PgCluster
    from bench.scale.pool import cache_root, load_pool
    from bench.scale.stores import Stores

    pool = load_pool()
    sizes = sorted(_sizes())
    results: dict[str, list[dict]] = {}
    for engine in _engines():
        results[engine] = []
        cluster = PgCluster(cache_root() / "pg") if engine == "postgresql" else None
        if cluster is not None:
            cluster.__enter__()
        try:
            stores = Stores(engine, cluster)
            for n in sizes:
                print(f"scale: {engine}, {n} videos ...", file=sys.stderr, flush=True)
                results[engine].append(measure_size(stores, n, pool, largest=n == sizes[-1]))
                RESULTS.mkdir(exist_ok=True)
                (RESULTS / "scale.json").write_text(json.dumps(results, indent=1, default=str))
        finally:
            if cluster is not None:
                cluster.__exit__(None, None, None)
    (RESULTS / "scale.md").write_text(markdown(results))
    print(markdown(results), file=sys.stderr)
    return summarise(results)


if __name__ == "__main__":
    from bench.common import format_table

    if sys.argv[1:2] == ["--from-json"]:  # the tables again from bench/results/scale.json, nothing measured
        saved = json.loads((RESULTS / "scale.json").read_text())
        print(readme_markdown(saved) if "--readme" in sys.argv else markdown(saved))
    else:
        print(format_table(run()))
