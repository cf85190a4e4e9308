"""Runs and their proposals: what produced a set of machine labels, and how far it got.

A :class:`~labeltool.store.models.Run` is one proposer run (or one propagation) with its
identity (proposer, params, model ids, prompt), code version, status and ``frames_done``.
Its machine output is kept in ``proposals`` (one row per run, frame and tool; see
:func:`labeltool.store.labels.apply_proposal`), which is also how a run knows which frames it
still has to do. Callers own the transaction (``store.read`` / ``store.write``).
"""

from __future__ import annotations

import socket
from typing import Any

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from labeltool.record import LabelRecord
from labeltool.store.db import RUN_OPEN_LOCK, advisory_lock
from labeltool.store.models import Frame, Proposal, Run, utcnow

RUNNING, FINISHED, FAILED = "running", "finished", "failed"


def host_name() -> str:
    return socket.gethostname()[:255]


def get_run(session: Session, run_id: int) -> Run | None:
    return session.get(Run, run_id)


def run_ids(session: Session) -> list[int]:
    return list(session.scalars(select(Run.id).order_by(Run.id)))


def runs_of(session: Session, proposer: str) -> list[Run]:
    """Every run of ``proposer``, newest first."""
    return list(session.scalars(select(Run).where(Run.proposer == proposer).order_by(Run.id.desc())))


def lock_run_opening(session: Session) -> None:
    """Serialise workers opening runs at once, so they find (or create) one shared run."""
    advisory_lock(session, RUN_OPEN_LOCK)


def add_run(
    session: Session, *, proposer: str, code_version: str, model_ids: dict[str, Any] | None = None,
    params: dict[str, Any] | None = None, prompt: str | None = None, status: str = RUNNING,
    frames_done: int = 0,
) -> Run:
    """A new run row (flushed, so it has its id); a finished run is stamped finished now."""
    now = utcnow()
    run = Run(
        proposer=proposer, model_ids=model_ids or {}, prompt=prompt, params=params or {},
        code_version=code_version, status=status, started_at=now,
        finished_at=now if status == FINISHED else None, frames_done=frames_done, host=host_name(),
    )
    session.add(run)
    session.flush()
    return run


def resume_run(session: Session, run: Run) -> None:
    """Set an earlier run back to running on this host (it continues where it stopped)."""
    run.status, run.finished_at, run.host = RUNNING, None, host_name()


def set_run_status(session: Session, run_id: int, status: str) -> None:
    finished = utcnow() if status == FINISHED else None
    session.execute(update(Run).where(Run.id == run_id).values(status=status, finished_at=finished))


def set_frames_done(session: Session, run_id: int, frames_done: int) -> None:
    session.execute(update(Run).where(Run.id == run_id).values(frames_done=frames_done))


def count_frame_done(session: Session, run_id: int) -> None:
    """One more frame done (an atomic increment: several workers share a run)."""
    session.execute(update(Run).where(Run.id == run_id).values(frames_done=Run.frames_done + 1))


def frames_without_proposal(session: Session, run_id: int, video_id: int) -> list[tuple[int, int]]:
    """``(frame_id, index)`` of the video's frames without a proposal of this run, in order.

    A lookup per frame of the video in the (run, frame, tool) index, never the run's whole list."""
    done = select(Proposal.id).where(Proposal.run_id == run_id, Proposal.frame_id == Frame.id).exists()
    rows = session.execute(
        select(Frame.id, Frame.index)
        .where(Frame.video_id == video_id, ~done)
        .order_by(Frame.index)
    ).all()
    return [(int(a), int(b)) for a, b in rows]


def run_proposals_at(session: Session, run_id: int, video_id: int, index: int) -> dict[str, LabelRecord]:
    """This run's proposals for frame ``index`` of the video, by tool (empty when none)."""
    rows = session.execute(
        select(Proposal).join(Frame, Frame.id == Proposal.frame_id)
        .where(Proposal.run_id == run_id, Frame.video_id == video_id, Frame.index == index)
    ).scalars().all()
    return {p.tool: LabelRecord.from_payload(p.payload) for p in rows}


def run_proposals(session: Session, run_id: int, video_id: int) -> list[LabelRecord]:
    """Every proposal of the run for the video, as records with ``frame_id`` set."""
    rows = session.execute(
        select(Proposal).join(Frame, Frame.id == Proposal.frame_id)
        .where(Frame.video_id == video_id, Proposal.run_id == run_id)
        .order_by(Proposal.id)
    ).scalars().all()
    return [LabelRecord.from_payload(p.payload, frame_id=p.frame_id) for p in rows]


def run_frames_count(session: Session, run_id: int) -> int:
    """Distinct frames with a proposal of the run (what ``frames_done`` counts)."""
    return int(session.scalar(select(func.count(func.distinct(Proposal.frame_id))).where(Proposal.run_id == run_id)) or 0)
