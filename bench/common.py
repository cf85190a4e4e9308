"""Shared benchmark helpers: timing with medians, the result row, and the table printer."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass
class Row:
    """One benchmark figure, optionally against a baseline measured in the same process."""

    area: str           # e.g. "ingest"
    name: str           # what was measured
    value: float
    unit: str           # "frames/s", "ms", ...
    baseline: float | None = None  # the reference route's figure, same unit
    baseline_name: str = ""
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.baseline in (None, 0):
            return None
        return self.value / self.baseline


def time_calls(fn: Callable[[], object], *, repeat: int = 5, warmup: int = 1) -> list[float]:
    """Wall seconds of ``repeat`` calls of ``fn`` after ``warmup`` untimed calls."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    if not s:
        return float("nan")
    k = (len(s) - 1) * q / 100.0
    lo, hi = int(k), min(int(k) + 1, len(s) - 1)
    return float(s[lo] + (s[hi] - s[lo]) * (k - lo))


def format_table(rows: list[Row]) -> str:
    head = ["area", "measure", "value", "unit", "baseline", "ratio", "note"]
    body = [
        [
            r.area, r.name, f"{r.value:.4g}", r.unit,
            f"{r.baseline:.4g} ({r.baseline_name})" if r.baseline is not None else "",
            f"{r.ratio:.2f}x" if r.ratio is not None else "", r.note,
        ]
        for r in rows
    ]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "| " + " | ".join(str(c).ljust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(head), sep, *(line(b) for b in body)])
