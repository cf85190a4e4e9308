"""Running a proposer over stored videos: a recorded, resumable run into the store.

- **The run**: one ``Run`` row per (proposer, params, model ids with revisions, prompt).
  Rerunning the same proposer with the same options continues that run instead of
  starting a new one; ``new_run=True`` forces a fresh run.
- **Atomic frames**: each frame's two labels (and the run's ``frames_done``) are written
  with :func:`labeltool.store.labels.apply_proposals` in one write transaction; models run
  outside any transaction. A run killed at any moment leaves whole frames only.
- **Resume**: the frames to do are the frames without a proposal of this run
  (:func:`frames_to_do`, the one function a multi-worker claim will replace). Where
  processing starts part-way through a video, the proposer is handed the run's own labels
  of the frame before, so temporal flags and tracking continue as if never stopped.
- Human labels are never overwritten: ``apply_proposal`` keeps them and stores the
  proposal only.
"""

from __future__ import annotations

import subprocess
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy.orm import Session

from labeltool import __version__
from labeltool.propose.base import FrameLabels, Proposer, VideoInfo, sample_indices
from labeltool.store import Store, claims, runs
from labeltool.store.labels import apply_proposals
from labeltool.store.runs import run_frames_count
from labeltool.store.videos import decode_jpeg_rgb, frame_jpegs, frame_jpegs_at, get_video, list_videos

if TYPE_CHECKING:
    from labeltool.store.models import Run, Video, WorkClaim

__all__ = ["RunSummary", "code_version", "find_run", "frames_to_do", "open_run", "previous_labels",
           "run_frames_count", "run_identity", "run_proposer"]

READ_CHUNK = 16  # frames decoded per read transaction


@dataclass
class RunSummary:
    """What one call of :func:`run_proposer` did."""

    run_id: int
    proposer: str
    resumed: bool
    videos: list[str]
    frames_done: int = 0          # frames written by this call
    frames_skipped: int = 0       # frames this run had already done
    outcomes: Counter = field(default_factory=Counter)  # apply_proposal results per tool label
    seconds: float = 0.0

    @property
    def frames_per_s(self) -> float:
        return self.frames_done / self.seconds if self.seconds > 0 else 0.0

    def lines(self) -> list[str]:
        how = "continued" if self.resumed else "started"
        out = [
            f"run {self.run_id} ({self.proposer}) {how}: {self.frames_done} frames proposed, "
            f"{self.frames_skipped} already done, {len(self.videos)} videos, {self.frames_per_s:.1f} frames/s"
        ]
        if self.outcomes:
            out.append("labels: " + ", ".join(f"{k} {v}" for k, v in sorted(self.outcomes.items())))
        if self.outcomes.get("kept-human"):
            out.append(f"{self.outcomes['kept-human']} human-edited labels kept; their proposals are stored as proposals only")
        return out


def code_version() -> str:
    """``<labeltool version>+g<git short sha>`` when run from a git checkout, else the version."""
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        sha = ""
    return f"{__version__}+g{sha}"[:64] if sha else __version__


def run_identity(proposer: Proposer) -> dict[str, Any]:
    return {"proposer": proposer.name, "params": proposer.params, "model_ids": proposer.model_ids,
            "prompt": proposer.prompt}


def find_run(session: Session, proposer: Proposer) -> Run | None:
    """The newest run with the same proposer, params, model ids and prompt."""
    ident = run_identity(proposer)
    for run in runs.runs_of(session, proposer.name):
        same = (run.params or {}) == ident["params"] and (run.model_ids or {}) == ident["model_ids"]
        if same and run.prompt == ident["prompt"]:
            return run
    return None


def open_run(store: Store, proposer: Proposer, *, new_run: bool = False) -> tuple[int, bool]:
    """``(run_id, resumed)``: the matching run set back to running, or a new one."""

    def _open(session: Session) -> tuple[int, bool]:
        runs.lock_run_opening(session)  # workers opening at once share one run
        run = None if new_run else find_run(session, proposer)
        if run is not None:
            runs.resume_run(session, run)
            return run.id, True
        ident = run_identity(proposer)
        run = runs.add_run(session, proposer=proposer.name, model_ids=ident["model_ids"], prompt=ident["prompt"],
                           params=ident["params"], code_version=code_version())
        return run.id, False

    return store.write(_open)


def frames_to_do(session: Session, run_id: int, video_id: int) -> list[tuple[int, int]]:
    """``(frame_id, index)`` of the video's frames without a proposal of this run, in order."""
    return runs.frames_without_proposal(session, run_id, video_id)


def previous_labels(session: Session, run_id: int, video_id: int, index: int) -> FrameLabels | None:
    """This run's labels of frame ``index`` of the video (None when there are none)."""
    if index < 0:
        return None
    return runs.run_proposals_at(session, run_id, video_id, index) or None


def _contiguous(todo: list[tuple[int, int]]) -> Iterator[list[tuple[int, int]]]:
    block: list[tuple[int, int]] = []
    for item in todo:
        if block and item[1] != block[-1][1] + 1:
            yield block
            block = []
        block.append(item)
    if block:
        yield block


def _decoded(store: Store, block: list[tuple[int, int]]) -> Iterator[tuple[int, np.ndarray]]:
    ids = {fid: idx for fid, idx in block}
    order = [fid for fid, _ in block]
    for start in range(0, len(order), READ_CHUNK):
        chunk = order[start:start + READ_CHUNK]
        blobs = store.read(lambda s, chunk=chunk: frame_jpegs(s, chunk))
        for fid in chunk:
            yield ids[fid], decode_jpeg_rgb(blobs[fid])


def video_sample(store: Store, video_id: int, frame_count: int, size: int) -> list[tuple[int, np.ndarray]]:
    """``(index, rgb)`` of ``size`` stored frames spread over the whole video (decoded outside
    the read transaction)."""
    wanted = sample_indices(frame_count, size)
    rows = store.read(lambda s: frame_jpegs_at(s, video_id, wanted))
    return [(index, decode_jpeg_rgb(jpeg)) for index, jpeg in rows]


def _write_frame(store: Store, run_id: int, frame_id: int, labels: FrameLabels) -> list[str]:
    def _tx(session: Session) -> list[str]:
        results = apply_proposals(session, [(frame_id, rec) for rec in labels.values()], run_id=run_id)
        if any(r != "duplicate" for r in results):
            runs.count_frame_done(session, run_id)
        return results

    return store.write(_tx)


RENEW_EVERY_FRAMES = 25


def run_proposer(
    store: Store,
    proposer: Proposer,
    *,
    videos: Sequence[str] | None = None,
    new_run: bool = False,
    progress: bool = False,
    max_frames: int | None = None,
    claim_ttl_s: float = claims.DEFAULT_TTL_S,
) -> RunSummary:
    """Propose labels for every frame of ``videos`` (default: all) that this run lacks."""
    from tqdm import tqdm

    def _plan(session: Session) -> list[tuple[Video, list[tuple[int, int]], int]]:
        chosen = [get_video(session, v) for v in videos] if videos else list_videos(session)
        return [(v, frames_to_do(session, run_id, v.id), v.frame_count) for v in chosen]

    chosen = store.read(lambda s: [get_video(s, v) for v in videos] if videos else list_videos(s))
    proposer.check_videos([_info(v) for v in chosen])  # before anything is written
    run_id, resumed = open_run(store, proposer, new_run=new_run)
    plan = store.read(_plan)
    summary = RunSummary(run_id=run_id, proposer=proposer.name, resumed=resumed, videos=[v.name for v, _, _ in plan])
    total = sum(len(todo) for _, todo, _ in plan)
    summary.frames_skipped = sum(n - len(todo) for _, todo, n in plan)
    if max_frames is not None:
        total = min(total, max_frames)
    bar = tqdm(total=total, unit="frame", desc=f"propose {proposer.name}", disable=not progress, smoothing=0.1)
    t0 = time.perf_counter()
    status = "failed"
    worker = claims.worker_name()
    videos_by_id = {v.id: v for v, _, _ in plan}
    claims.ensure_claims(store, run_id, list(videos_by_id))
    held: WorkClaim | None = None
    try:
        # Videos are claimed one at a time, so several workers can share a run (store/claims.py).
        while (claim := claims.claim_next(store, run_id, list(videos_by_id), worker, claim_ttl_s)) is not None:
            held = claim
            video = videos_by_id[claim.video_id]
            todo = store.read(lambda s, vid=video.id: frames_to_do(s, run_id, vid))
            info = _info(video)
            if proposer.video_sample_size and todo:
                proposer.prepare_video(info, video_sample(store, video.id, video.frame_count, proposer.video_sample_size))
            for block in _contiguous(todo):
                if max_frames is not None and summary.frames_done >= max_frames:
                    break
                first = block[0][1]
                before = store.read(lambda s, vid=video.id, i=first - 1: previous_labels(s, run_id, vid, i))
                proposer.start_video(info, before)
                frame_ids = {idx: fid for fid, idx in block}
                for index, labels in proposer.propose(_decoded(store, block)):
                    summary.outcomes.update(_write_frame(store, run_id, frame_ids[index], labels))
                    summary.frames_done += 1
                    bar.update(1)
                    if summary.frames_done % RENEW_EVERY_FRAMES == 0:
                        claims.renew(store, claim.id, worker, claim_ttl_s)
                    if max_frames is not None and summary.frames_done >= max_frames:
                        break
            if max_frames is not None and summary.frames_done >= max_frames and frames_to_do_any(store, run_id, video.id):
                break  # stopped early: the claim is released below for the next run
            claims.finish(store, claim.id, worker)
            held = None
        status = "finished" if _all_done(store, run_id, plan) else "running"  # running = resumable
    finally:
        if held is not None:  # stopped early or failed: hand the video back at once
            claims.release(store, held.id, worker)
        bar.close()
        summary.seconds = time.perf_counter() - t0
        store.write(lambda s: runs.set_run_status(s, run_id, status))
    return summary


def _info(video: Video) -> VideoInfo:
    return VideoInfo(video_id=video.id, name=video.name, size_wh=(video.width, video.height),
                     fps=video.stored_fps, frame_count=video.frame_count)


def frames_to_do_any(store: Store, run_id: int, video_id: int) -> bool:
    return bool(store.read(lambda s: frames_to_do(s, run_id, video_id)))


def _all_done(store: Store, run_id: int, plan: list) -> bool:
    return store.read(lambda s: all(not frames_to_do(s, run_id, v.id) for v, _, _ in plan))
