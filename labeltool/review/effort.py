"""Annotation effort from the append-only revision history (pure).

Every change of a label is one row of ``revisions`` with its action, user and time, so the
effort of a finished label is read back from history; nothing extra is logged.

- A label's **proposal** is the machine label the person started from: the ``after`` of its
  latest ``propose`` revision before its first human revision (for labels nobody touched
  yet: the latest one). A label whose first revision is a person's was drawn **from
  scratch** (proposer ``scratch``). Its proposer, run and model come from that proposal: the
  run's proposer name, the run id, and the model id (``Run.model_ids["model_id"]``, else
  the proposal's ``flags["model_id"]``).
- **Actions** on a label: its human revisions (every action except ``propose``). **Edits**:
  the actions that change what the label says, i.e. all but the decisions
  (:data:`DECISIONS`: accept, reject and their frame-wide forms). Marking a proposed mask
  absent is an edit; an undo is an edit (a person did it).
- A label is **accepted** when its current status is in ``LabelStatus.EXPORTABLE``
  (accepted or absent: a finished label the export takes); it is **accepted unmodified**
  when it has a proposal and no edit. Its **correction IoU** is the mask IoU of the proposal
  and the accepted label (two empty masks: 1.0), its **tip px** the tip displacement (when
  both have a tip). ``edits_per_label`` = edits on accepted labels / accepted labels.
- **Active seconds**: per user, revisions in time order; each revision is credited with the
  time since that user's previous revision when the gap is at most :data:`MAX_GAP_S`
  (300 s), else 0 (a break: the first action of a sitting counts 0 s). Revisions saved in
  one transaction (both tools of a frame) are 0 s apart. A **finished frame** is a frame
  whose labels are done in that lane (``frame_done``: accepted, rejected or absent, both
  tools); ``active_s_per_frame`` = seconds credited to revisions on finished frames /
  finished frames. Time spent on frames not yet finished is in ``active_s`` only.

Groups: per resident (the user who made the revision; a label's accepted/edits figures go
to the user of its last action), per video, per proposer, per run and per model. A frame
whose two tools came from different proposers counts as a finished frame of both, with
each tool's seconds in its own group.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

from labeltool.masks import RLE, rle_iou
from labeltool.record import LabelStatus, frame_done

DECISIONS = frozenset({"accept", "accept-frame", "reject", "reject-frame"})
MAX_GAP_S = 300.0
SCRATCH = "scratch"
GROUPS = ("resident", "video", "proposer", "run", "model")


@dataclass(frozen=True)
class RevisionFact:
    """One revision: who did what to which label, when (``proposal`` only for ``propose`` rows)."""

    label_id: int
    version: int
    user: str | None
    action: str
    created_at: datetime
    proposal: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class LabelFact:
    """The current label (its final content) and where it sits."""

    label_id: int
    video: str
    frame_id: int
    frame_index: int
    lane: int
    tool: str
    status: str
    rle: RLE
    tip_xy: tuple[float, float] | None


@dataclass(frozen=True)
class Origin:
    """Where a label's proposal came from (``proposer == SCRATCH``: no proposal)."""

    proposer: str
    run_id: int | None = None
    model: str | None = None


def _r(v: float | None, digits: int = 4) -> float | None:
    return None if v is None else round(float(v), digits)


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(values)) if values else None


def worked_from(revisions: Sequence[RevisionFact]) -> Mapping[str, Any] | None:
    """The proposal payload a person started from (see the module docstring)."""
    proposal = None
    for rev in sorted(revisions, key=lambda r: r.version):
        if rev.action != "propose":
            return proposal
        proposal = rev.proposal
    return proposal


def active_seconds(revisions: Iterable[RevisionFact], *, max_gap_s: float = MAX_GAP_S) -> dict[tuple[int, int], float]:
    """``(label_id, version) -> seconds`` credited to each human revision."""
    by_user: dict[str, list[RevisionFact]] = {}
    for rev in revisions:
        if rev.action != "propose" and rev.user is not None:
            by_user.setdefault(rev.user, []).append(rev)
    out: dict[tuple[int, int], float] = {}
    for revs in by_user.values():
        revs.sort(key=lambda r: (r.created_at, r.label_id, r.version))
        previous = None
        for rev in revs:
            gap = 0.0 if previous is None else (rev.created_at - previous).total_seconds()
            out[(rev.label_id, rev.version)] = gap if gap <= max_gap_s else 0.0
            previous = rev.created_at
    return out


def label_rows(labels: Iterable[LabelFact], revisions: Iterable[RevisionFact],
               origin_of: Callable[[Mapping[str, Any] | None], Origin],
               iou_of: Callable[[LabelFact, Mapping[str, Any]], float] | None = None) -> list[dict]:
    """One row per label a person touched: origin, actions, edits, seconds, acceptance, correction.

    ``iou_of(label, proposal)`` gives the correction IoU when it is known already (the report's
    memo); by default it is computed from the proposal's and the label's RLEs."""
    revisions = list(revisions)
    by_label: dict[int, list[RevisionFact]] = {}
    for rev in revisions:
        by_label.setdefault(rev.label_id, []).append(rev)
    seconds = active_seconds(revisions)
    labels = list(labels)
    statuses: dict[tuple[int, int], dict[str, str]] = {}
    for lab in labels:
        statuses.setdefault((lab.frame_id, lab.lane), {})[lab.tool] = lab.status
    rows = []
    for lab in labels:
        revs = sorted(by_label.get(lab.label_id, []), key=lambda r: r.version)
        human = [r for r in revs if r.action != "propose" and r.user is not None]
        if not human:
            continue
        proposal = worked_from(revs)
        origin = origin_of(proposal)
        edits = sum(r.action not in DECISIONS for r in human)
        accepted = lab.status in LabelStatus.EXPORTABLE
        iou = tip = None
        if accepted and proposal is not None:
            iou = iou_of(lab, proposal) if iou_of is not None else rle_iou(proposal["rle"], lab.rle)
            p_tip = proposal.get("tip_xy")
            if p_tip is not None and lab.tip_xy is not None:
                tip = math.hypot(p_tip[0] - lab.tip_xy[0], p_tip[1] - lab.tip_xy[1])
        secs_by_user: dict[str, float] = {}
        for r in human:
            secs_by_user[r.user] = secs_by_user.get(r.user, 0.0) + seconds.get((r.label_id, r.version), 0.0)
        rows.append({
            "label_id": lab.label_id, "video": lab.video, "frame_id": lab.frame_id, "frame": lab.frame_index,
            "lane": lab.lane, "tool": lab.tool, "status": lab.status, "resident": human[-1].user,
            "proposer": origin.proposer, "run": origin.run_id, "model": origin.model,
            "actions": len(human), "edits": edits, "active_s": _r(sum(secs_by_user.values()), 3),
            "seconds_by_user": secs_by_user,
            "frame_done": frame_done(statuses.get((lab.frame_id, lab.lane), {})),
            "accepted": accepted, "has_proposal": proposal is not None,
            "unmodified": bool(accepted and proposal is not None and edits == 0),
            "correction_iou": _r(iou, 6), "tip_px": _r(tip, 6),
        })
    return rows


def _summary(rows: Sequence[dict], seconds_of: Callable[[dict], float]) -> dict:
    accepted = [r for r in rows if r["accepted"]]
    proposed = [r for r in accepted if r["has_proposal"]]
    ious = [r["correction_iou"] for r in proposed if r["correction_iou"] is not None]
    tips = [r["tip_px"] for r in proposed if r["tip_px"] is not None]
    done_frames = {(r["frame_id"], r["lane"]) for r in rows if r["frame_done"]}
    done_seconds = sum(seconds_of(r) for r in rows if r["frame_done"])
    edits = sum(r["edits"] for r in accepted)
    return {
        "labels": len(rows), "accepted": len(accepted),
        "actions": sum(r["actions"] for r in rows), "edits": edits,
        "edits_per_label": _r(edits / len(accepted), 3) if accepted else None,
        "frames_done": len(done_frames),
        "active_s": _r(sum(seconds_of(r) for r in rows), 1),
        "active_s_per_frame": _r(done_seconds / len(done_frames), 2) if done_frames else None,
        "proposals": len(proposed), "unmodified": sum(r["unmodified"] for r in proposed),
        "unmodified_pct": _r(100.0 * sum(r["unmodified"] for r in proposed) / len(proposed), 2) if proposed else None,
        "median_correction_iou": _r(_median(ious)), "median_tip_px": _r(_median(tips), 3),
    }


def summarise_effort(rows: Sequence[dict], by: str | None) -> list[dict]:
    """Effort per value of ``by`` (one of :data:`GROUPS`; ``None``: one overall row).

    Per resident, each label row counts for the user of its last action, and its seconds
    for whoever spent them (a label two people worked on adds seconds to both)."""
    if by is None:
        return [{"group": "all", **_summary(rows, lambda r: r["active_s"])}] if rows else []
    if by not in GROUPS:
        raise ValueError(f"unknown effort group {by!r}; choose one of {', '.join(GROUPS)}")
    groups: dict[Any, list[dict]] = {}
    if by == "resident":
        for r in rows:
            for user in {r["resident"], *r["seconds_by_user"]}:
                groups.setdefault(user, [])
        out = []
        for user in sorted(groups, key=str):
            mine = [r for r in rows if r["resident"] == user]
            theirs = [r for r in rows if user in r["seconds_by_user"]]
            s = _summary(mine, lambda r, u=user: r["seconds_by_user"].get(u, 0.0))
            secs = _summary(theirs, lambda r, u=user: r["seconds_by_user"].get(u, 0.0))
            out.append({"resident": user, **s, "active_s": secs["active_s"],
                        "frames_done": secs["frames_done"], "active_s_per_frame": secs["active_s_per_frame"]})
        return out
    for r in rows:
        if r[by] is not None:
            groups.setdefault(r[by], []).append(r)
    return [{by: key, **_summary(groups[key], lambda r: r["active_s"])} for key in sorted(groups, key=str)]


def effort_report(rows: Sequence[dict]) -> dict[str, list[dict]]:
    """``overall`` and ``by_<group>`` summaries; ``labels`` the per-label rows (JSON-safe)."""
    out = {"overall": summarise_effort(rows, None)}
    for group in GROUPS:
        out[f"by_{group}"] = summarise_effort(rows, group)
    out["labels"] = [{k: v for k, v in r.items() if k != "seconds_by_user"} for r in rows]
    return out
