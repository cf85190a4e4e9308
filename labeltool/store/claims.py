"""Work claims: several proposer workers sharing one store, each video done by one worker.

A run has one ``work_claims`` row per video (created by whichever worker opens the run
first; the unique constraint keeps it to one). A worker takes the next open or expired claim
with ``SELECT ... FOR UPDATE SKIP LOCKED`` on PostgreSQL — workers never wait on each other
and never take the same row — and on SQLite inside ``BEGIN IMMEDIATE``, which serialises
claimers. A claim expires ``ttl_s`` seconds after it was taken or last renewed, so a crashed
worker's video is taken over; frames it already committed are skipped (proposals are unique
per run, frame and tool), so no frame is stored twice.
"""

from __future__ import annotations

import os
import socket
from datetime import timedelta

from sqlalchemy import or_, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from labeltool.store.db import Store
from labeltool.store.models import Video, WorkClaim, utcnow

DEFAULT_TTL_S = 300.0


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"[:255]


def pid_alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def release_dead_local(store: Store, run_id: int) -> int:
    """Reopen claims held by workers of this host whose process is gone (killed, crashed).

    Claims of other hosts are only taken over when they expire."""
    host = socket.gethostname()

    def go(session: Session) -> int:
        n = 0
        for row in session.scalars(select(WorkClaim).where(WorkClaim.run_id == run_id, WorkClaim.status == "claimed")):
            owner_host, _, pid = (row.worker or "").rpartition(":")
            if owner_host == host and pid.isdigit() and not pid_alive(int(pid)):
                row.status, row.worker, row.expires_at = "open", None, None
                n += 1
        return n
    return store.write(go)


def ensure_claims(store: Store, run_id: int, video_ids: list[int]) -> None:
    """One claim row per video of the run (idempotent, safe when workers race), and the
    claims of dead local workers reopened."""
    def go(session: Session) -> None:
        have = set(session.scalars(select(WorkClaim.video_id).where(WorkClaim.run_id == run_id)))
        for vid in video_ids:
            if vid not in have:
                n = session.scalar(select(Video.frame_count).where(Video.id == vid)) or 0
                session.add(WorkClaim(run_id=run_id, video_id=vid, frame_start=0, frame_end=n, status="open"))
    try:
        store.write(go)
    except IntegrityError:  # another worker created them at the same moment
        store.write(go)
    release_dead_local(store, run_id)


def claim_next(store: Store, run_id: int, video_ids: list[int], worker: str,
               ttl_s: float = DEFAULT_TTL_S) -> WorkClaim | None:
    """Take the next open (or expired) claim among ``video_ids``; ``None`` when all are taken or done."""
    def go(session: Session) -> WorkClaim | None:
        now = utcnow()
        row = session.scalars(
            select(WorkClaim)
            .where(
                WorkClaim.run_id == run_id,
                WorkClaim.video_id.in_(video_ids),
                WorkClaim.status != "done",
                or_(WorkClaim.status == "open", WorkClaim.expires_at < now),
            )
            .order_by(WorkClaim.id)
            .limit(1)
            .with_for_update(skip_locked=True)
        ).first()
        if row is None:
            return None
        row.status, row.worker, row.expires_at = "claimed", worker, now + timedelta(seconds=ttl_s)
        session.flush()
        return row
    return store.write(go)


def renew(store: Store, claim_id: int, worker: str, ttl_s: float = DEFAULT_TTL_S) -> bool:
    """Extend a claim this worker holds; ``False`` if someone took it over meanwhile."""
    def go(session: Session) -> bool:
        row = session.get(WorkClaim, claim_id, with_for_update=True)
        if row is None or row.worker != worker or row.status != "claimed":
            return False
        row.expires_at = utcnow() + timedelta(seconds=ttl_s)
        return True
    return store.write(go)


def release(store: Store, claim_id: int, worker: str) -> None:
    """Reopen a claim this worker holds (it stopped before finishing the video)."""
    def go(session: Session) -> None:
        row = session.get(WorkClaim, claim_id)
        if row is not None and row.worker == worker and row.status == "claimed":
            row.status, row.worker, row.expires_at = "open", None, None
    store.write(go)


def finish(store: Store, claim_id: int, worker: str) -> None:
    def go(session: Session) -> None:
        row = session.get(WorkClaim, claim_id, with_for_update=True)
        if row is not None and row.worker == worker:
            row.status, row.expires_at = "done", None
    store.write(go)
