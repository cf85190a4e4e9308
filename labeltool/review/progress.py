"""Progress per video and per resident, and throughput from the revision history (pure).

Units: a *label* is one tool in one frame (two per frame); progress counts labels and frames.
"Done" is the project's one meaning (:mod:`labeltool.record`): a label is done when its
status is in ``LabelStatus.DONE`` (accepted, rejected, absent); a frame when both its labels
are. ``corrected`` labels are counted, but as work in progress: they are still to do.

- A video's **work set** is the frames chosen for it (``FrameSelection``; every frame for an
  assigned video without a selection), plus any frame someone already labelled by hand
  (``LabelStatus.HUMAN``). Its expected labels are ``2 × frames``; ``to_do`` is the expected
  labels whose current label (in the lane) is not done, ``frames_done`` the frames whose two
  labels are; ``corrected / accepted / rejected / absent`` count current labels by status.
- A resident's **assigned labels** are the expected labels of the videos assigned to them
  in their lane, and ``to_do`` those not done yet (by anyone, in that lane). Their status
  counts are the current labels they were last to save, in any lane.
- **Throughput** counts, per user and clock hour (UTC), the distinct frames they changed by
  hand (every revision except ``propose``). ``frames_per_hour`` is the mean over the hours in
  which they worked: ``sum of frames per active hour / active hours``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime

from labeltool.record import TOOLS, LabelStatus

STATUS_COLUMNS = tuple(s.value for s in LabelStatus if s.is_human)  # corrected, accepted, rejected, absent
DONE = LabelStatus.DONE
HUMAN = LabelStatus.HUMAN


@dataclass(frozen=True)
class LabelFact:
    video: str
    frame_id: int
    tool: str
    lane: int
    status: str
    author: str | None = None


@dataclass(frozen=True)
class RevisionFact:
    user: str
    video: str
    frame_id: int
    action: str
    created_at: datetime


@dataclass(frozen=True)
class AssignmentFact:
    video: str
    user: str
    lane: int = 0


def _pct(part: int, whole: int) -> float:
    return round(100.0 * part / whole, 2) if whole else 0.0


def work_sets(
    selected: Mapping[str, set[int]], assigned_all: Mapping[str, set[int]], labels: Iterable[LabelFact]
) -> dict[str, set[int]]:
    """``video -> frame ids`` to annotate (see the module docstring)."""
    out = {v: set(f) for v, f in selected.items()}
    for v, frames in assigned_all.items():
        if not out.get(v):
            out[v] = set(frames)
    for lab in labels:
        if lab.status in HUMAN:
            out.setdefault(lab.video, set()).add(lab.frame_id)
    return out


def _lane_status(labels: Iterable[LabelFact], lane: int) -> dict[tuple[int, str], LabelFact]:
    return {(lab.frame_id, lab.tool): lab for lab in labels if lab.lane == lane}


def video_progress(work: Mapping[str, set[int]], labels: Sequence[LabelFact], *, lane: int = 0) -> list[dict]:
    """One row per video with work: frames, labels, to do, counts per status, done frames, percent done."""
    current = _lane_status(labels, lane)
    rows = []
    for video in sorted(work):
        frames = work[video]
        counts = dict.fromkeys(STATUS_COLUMNS, 0)
        done = frames_done = 0
        for f in frames:
            frame_is_done = True
            for tool in TOOLS:
                lab = current.get((f, tool))
                if lab is not None and lab.status in HUMAN:
                    counts[lab.status] += 1
                label_done = lab is not None and lab.status in DONE
                done += label_done
                frame_is_done &= label_done
            frames_done += frame_is_done
        expected = len(TOOLS) * len(frames)
        rows.append({
            "video": video, "frames": len(frames), "labels": expected, "to_do": expected - done,
            **counts, "frames_done": frames_done, "done_pct": _pct(done, expected),
        })
    return rows


def throughput(revisions: Iterable[RevisionFact]) -> list[dict]:
    """One row per (user, hour): distinct frames changed by hand and the number of changes."""
    buckets: dict[tuple[str, datetime], tuple[set[int], list[int]]] = {}
    for r in revisions:
        if r.action == "propose":
            continue
        hour = r.created_at.replace(minute=0, second=0, microsecond=0)
        frames, edits = buckets.setdefault((r.user, hour), (set(), [0]))
        frames.add(r.frame_id)
        edits[0] += 1
    return [
        {"user": user, "hour": hour.strftime("%Y-%m-%d %H:00"), "frames": len(frames), "edits": edits[0]}
        for (user, hour), (frames, edits) in sorted(buckets.items())
    ]


def throughput_summary(rows: Iterable[dict]) -> dict[str, dict]:
    """``user -> {active_hours, frames, frames_per_hour}`` from :func:`throughput` rows."""
    out: dict[str, dict] = {}
    for r in rows:
        s = out.setdefault(r["user"], {"active_hours": 0, "frames": 0, "edits": 0})
        s["active_hours"] += 1
        s["frames"] += r["frames"]
        s["edits"] += r["edits"]
    for s in out.values():
        s["frames_per_hour"] = round(s["frames"] / s["active_hours"], 2)
    return dict(sorted(out.items()))


def resident_progress(
    assignments: Sequence[AssignmentFact],
    work: Mapping[str, set[int]],
    labels: Sequence[LabelFact],
    *,
    users: Iterable[str] = (),
    rates: Mapping[str, dict] | None = None,
) -> list[dict]:
    """One row per resident (assigned or author): videos, assigned labels, to do, status counts, rate."""
    by_lane: dict[int, dict[tuple[int, str], LabelFact]] = {}
    for lab in labels:
        by_lane.setdefault(lab.lane, {})[(lab.frame_id, lab.tool)] = lab
    authored: dict[str, dict[str, int]] = {}
    for lab in labels:
        if lab.author and lab.status in HUMAN:
            tally = authored.setdefault(lab.author, dict.fromkeys(STATUS_COLUMNS, 0))
            tally[lab.status] += 1
    names = set(users) | {a.user for a in assignments} | set(authored)
    rows = []
    for user in sorted(names):
        mine = [a for a in assignments if a.user == user]
        assigned = to_do = 0
        for a in mine:
            frames = work.get(a.video, set())
            current = by_lane.get(a.lane, {})
            assigned += len(TOOLS) * len(frames)
            to_do += sum(
                1 for f in frames for t in TOOLS
                if not ((lab := current.get((f, t))) and lab.status in DONE)
            )
        counts = authored.get(user, dict.fromkeys(STATUS_COLUMNS, 0))
        rate = (rates or {}).get(user, {})
        rows.append({
            "resident": user, "videos": len(mine), "assigned_labels": assigned, "to_do": to_do, **counts,
            "active_hours": rate.get("active_hours", 0), "frames_per_hour": rate.get("frames_per_hour", 0.0),
        })
    return rows
