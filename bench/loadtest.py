"""Concurrent-editor load: N processes saving edits to overlapping labels, then an audit.

Used by the reliability tests (short runs) and ``bench/bench_reliability.py`` (60 s). Each
editor repeatedly loads a random label of a small shared set, changes its mask and saves it
with the version it loaded, exactly as the UI's save callback does through
:func:`labeltool.store.labels.save_label`. The audit checks that every save reported as
successful is in the revision history with the same content (a *lost* edit would be one that
was acknowledged but is not there), and that refused saves left no trace.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from sqlalchemy import select
from sqlalchemy.exc import OperationalError

from labeltool.record import LabelStatus
from labeltool.store.db import Store
from labeltool.store.labels import EditConflict, get_label, save_label
from labeltool.store.models import Label, Revision


@dataclass
class EditorCounts:
    attempted: int = 0
    saved: int = 0
    conflicts: int = 0
    locked: int = 0  # "database is locked" surfaced to the editor
    errors: int = 0
    lost: int = 0


def _editor(url: str, user_id: int, targets: list[tuple[int, str]], seconds: float, seed: int, out: str) -> None:
    store = Store.open(url, migrate=False)
    rng = random.Random(seed)
    counts = EditorCounts()
    acks: list[tuple[int, int, str]] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        frame_id, tool = rng.choice(targets)
        counts.attempted += 1
        try:
            current = store.read(lambda s, f=frame_id, t=tool: get_label(s, f, t))
            h, w = current.size_hw
            mask = np.zeros((h, w), bool)
            x0, y0 = rng.randrange(0, w - 20), rng.randrange(0, h - 20)
            mask[y0:y0 + rng.randrange(5, 20), x0:x0 + rng.randrange(5, 20)] = True
            edited = current.with_changes(mask=mask, status=LabelStatus.CORRECTED, source="human", score=None, tip_xy=None)
            saved = store.write(lambda s, rec=edited, f=frame_id, v=current.version: save_label(
                s, rec, frame_id=f, expected_version=v, user_id=user_id))
            acks.append((saved.label_id, saved.version, saved.rle["counts"]))
            counts.saved += 1
        except EditConflict:
            counts.conflicts += 1
        except OperationalError as exc:
            if "locked" in str(exc).lower():
                counts.locked += 1
            else:
                counts.errors += 1
        except Exception:  # counted and reported, never hidden
            counts.errors += 1
    store.close()
    Path(out).write_text(json.dumps({"counts": asdict(counts), "acks": acks}))


def audit(store: Store, acks: list[tuple[int, int, str]]) -> int:
    """Number of acknowledged saves missing from the revision history."""
    def go(s):
        rows = s.execute(select(Revision.label_id, Revision.version, Revision.after)).all()
        have = {(lid, ver): after["rle"]["counts"] for lid, ver, after in rows}
        return sum(1 for lid, ver, counts in acks if have.get((lid, ver)) != counts)
    return store.read(go)


def run_editors(url: str, user_ids: list[int], targets: list[tuple[int, str]], seconds: float,
                workdir: Path) -> EditorCounts:
    """Run one process per user id for ``seconds``; returns the summed, audited counts."""
    ctx = mp.get_context("spawn")
    outs = [workdir / f"editor{i}.json" for i in range(len(user_ids))]
    procs = [ctx.Process(target=_editor, args=(url, uid, targets, seconds, i, str(out)))
             for i, (uid, out) in enumerate(zip(user_ids, outs))]
    for p in procs:
        p.start()
    for p in procs:
        p.join(seconds + 120)
    total = EditorCounts()
    acks: list[tuple[int, int, str]] = []
    for p, out in zip(procs, outs):
        if p.exitcode != 0 or not out.exists():
            total.errors += 1
            continue
        data = json.loads(out.read_text())
        for k, v in data["counts"].items():
            setattr(total, k, getattr(total, k) + v)
        acks.extend(tuple(a) for a in data["acks"])
    store = Store.open(url, migrate=False)
    total.lost = audit(store, acks)
    # every label's current content is the last acknowledged save of it
    final = store.read(lambda s: {r.id: (r.version, r.rle_counts) for r in s.scalars(select(Label))})
    store.close()
    last: dict[int, tuple[int, str]] = {}
    for lid, ver, counts in acks:
        if ver > last.get(lid, (0, ""))[0]:
            last[lid] = (ver, counts)
    total.lost += sum(1 for lid, (ver, counts) in last.items() if final.get(lid) != (ver, counts))
    return total


def make_targets(frame_ids: list[int]) -> list[tuple[int, str]]:
    """Both tools of each frame: the shared set every editor picks from."""
    return [(f, t) for f in frame_ids for t in ("left", "right")]

