"""CSV export of every report table (one file per table; columns in first-seen order)."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

# file stem -> path into the report dict
TABLES: dict[str, tuple[str, ...]] = {
    "videos": ("videos",),
    "residents": ("residents",),
    "throughput": ("throughput",),
    "quality_by_video": ("quality", "by_video"),
    "quality_by_stratum": ("quality", "by_stratum"),
    "quality_by_proposer": ("quality", "by_proposer"),
    "quality_by_resident": ("quality", "by_resident"),
    "agreement_by_pair": ("agreement", "by_pair"),
    "agreement_by_video": ("agreement", "by_video"),
    "effort_overall": ("effort", "overall"),
    "effort_by_resident": ("effort", "by_resident"),
    "effort_by_video": ("effort", "by_video"),
    "effort_by_proposer": ("effort", "by_proposer"),
    "effort_by_run": ("effort", "by_run"),
    "effort_by_model": ("effort", "by_model"),
    "effort_labels": ("effort", "labels"),
    "models": ("models",),
    "corrections": ("corrections",),
    "agreements": ("agreements",),
}


def report_table(report: dict[str, Any], name: str) -> list[dict]:
    if name not in TABLES:
        raise KeyError(f"unknown table {name!r}; choose one of {', '.join(TABLES)}")
    node: Any = report
    for key in TABLES[name]:
        node = node[key]
    return list(node)


def columns_of(rows: Sequence[dict]) -> list[str]:
    cols: list[str] = []
    for r in rows:
        cols.extend(k for k in r if k not in cols)
    return cols


def rows_to_csv_text(rows: Sequence[dict], columns: Sequence[str] | None = None) -> str:
    """CSV text with a header row; ``None`` becomes an empty cell."""
    cols = list(columns or columns_of(rows))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols)
    for r in rows:
        writer.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    return buf.getvalue()


def save_csv(rows: Sequence[dict], path: Path, columns: Sequence[str] | None = None) -> Path:
    path = Path(path)
    path.write_text(rows_to_csv_text(rows, columns), encoding="utf-8")
    return path


def save_report_csv(report: dict[str, Any], out_dir: Path) -> list[Path]:
    """Write every table of the report as ``out_dir/<table>.csv``; returns the paths."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise FileExistsError(f"{out_dir} is a file; pass a folder to --csv")
    out_dir.mkdir(parents=True, exist_ok=True)
    return [save_csv(report_table(report, name), out_dir / f"{name}.csv") for name in TABLES]
