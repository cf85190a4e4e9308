"""8 concurrent editor processes for 60 s on SQLite and on PostgreSQL (see bench/loadtest.py)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from bench.common import Row
from bench.loadtest import make_targets, run_editors

SECONDS = float(os.environ.get("LABELTOOL_BENCH_EDIT_SECONDS", "60"))


def run() -> list[Row]:
    from tests.pg import PostgresServer
    from tests.reliability.test_concurrent_editors import EDITORS, seed_store

    rows: list[Row] = []
    server = PostgresServer()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for name, url in (("sqlite", f"sqlite:///{Path(tmp) / 'edit.db'}"), ("postgresql", server.new_database())):
                frames, users = seed_store(url)
                c = run_editors(url, users[:EDITORS], make_targets(frames), SECONDS, Path(tmp))
                note = f"{EDITORS} editors, {len(frames) * 2} shared labels, {SECONDS:.0f} s"
                rows += [
                    Row("reliability", f"{name}: edits saved", c.saved / SECONDS, "edits/s", note=note),
                    Row("reliability", f"{name}: attempted / saved / conflicts", c.attempted, "edits",
                        note=f"saved {c.saved}, refused as conflicts {c.conflicts}"),
                    Row("reliability", f"{name}: lost + 'database is locked' + errors", c.lost + c.locked + c.errors,
                        "edits", note=f"lost {c.lost}, locked {c.locked}, errors {c.errors} (must be 0)"),
                ]
    finally:
        server.stop()
    return rows
