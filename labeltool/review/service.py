"""The lead's report: read the store once, hand plain facts to the pure progress/quality code.

:func:`build_report` returns one JSON-safe dict (what ``labeltool progress --json`` prints
and what the dashboard shows): ``totals``, ``videos``, ``residents``, ``throughput``,
``quality`` (per video, stratum, proposer, resident, overall), ``agreement`` (per pair,
video, overall), ``effort`` (:mod:`~labeltool.review.effort`: overall and per resident,
video, proposer, run and model, with the per-label rows), ``models`` (the Models view: each
registered model's training, held-out score and the effort its proposals left) and the
per-label ``corrections`` / ``agreements`` rows behind them.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime
from typing import Any, NamedTuple

from sqlalchemy import select
from sqlalchemy.orm import Session

from labeltool.curate.users import GOLD_LANE_OFFSET
from labeltool.record import LabelStatus, frame_difficult
from labeltool.review.effort import (
    SCRATCH,
    LabelFact as EffortLabel,
    Origin,
    RevisionFact as EffortRevision,
    effort_report,
    label_rows,
)
from labeltool.review.progress import (
    STATUS_COLUMNS,
    AssignmentFact,
    LabelFact,
    RevisionFact,
    resident_progress,
    throughput,
    throughput_summary,
    video_progress,
    work_sets,
)
from labeltool.review.quality import (
    COMPARED,
    AgreementFact,
    CorrectionFact,
    agreements_to_rows,
    corrections_to_rows,
    summarise,
)
from labeltool.store import Store
from labeltool.store.db import id_chunks as _chunks
from labeltool.store.labels import record_from_row
from labeltool.store.models import (
    Assignment,
    Frame,
    FrameSelection,
    Label,
    Proposal,
    Revision,
    Run,
    SamplingDecision,
    User,
    Video,
)
from labeltool.store.models_registry import list_models

UNSAMPLED = "unsampled"




def _strata(session: Session) -> dict[int, tuple[str, str | None]]:
    """``video_id -> (stratum, batch)`` of the latest decision that picked it."""
    out: dict[int, tuple[str, str | None]] = {}
    for d in session.scalars(select(SamplingDecision).order_by(SamplingDecision.id)):
        if d.picked:
            out[d.video_id] = (d.stratum, d.batch)
    return out


def _first_proposals(session: Session, rows: list[Any]) -> dict[int, dict[str, Any]]:
    """``label_id -> payload`` of the label's first proposal (revision, else proposals table)."""
    out: dict[int, dict[str, Any]] = {}
    ids = [r.id for r in rows]
    for chunk in _chunks(ids):
        q = (select(Revision.label_id, Revision.after)
             .where(Revision.label_id.in_(chunk), Revision.action == "propose")
             .order_by(Revision.label_id, Revision.version))
        for label_id, after in session.execute(q):
            out.setdefault(label_id, after)
    missing = [r for r in rows if r.id not in out]
    by_frame_tool = {(r.frame_id, r.tool): r.id for r in missing}
    for chunk in _chunks(sorted({r.frame_id for r in missing})):
        q = select(Proposal.frame_id, Proposal.tool, Proposal.payload).where(Proposal.frame_id.in_(chunk))
        for frame_id, tool, payload in session.execute(q.order_by(Proposal.id)):
            label_id = by_frame_tool.get((frame_id, tool))
            if label_id is not None:
                out.setdefault(label_id, payload)
    return out


class _HumanRevision(NamedTuple):
    label_id: int
    version: int
    user_id: int
    action: str
    created_at: datetime


def _effort_facts(session: Session, vname: dict[int, str], user_ids: list[int],
                  name: Any) -> tuple[list[EffortLabel], list[EffortRevision]]:
    """Every label a person changed, with its whole revision history (proposal payloads included).

    People's revisions are read by person (the index on user_id, created_at), then put in the
    order they were made, so the machine's ``propose`` revisions are read only for those labels."""
    human = [r for _id, *r in sorted(session.execute(
        select(Revision.id, Revision.label_id, Revision.version, Revision.user_id, Revision.action, Revision.created_at)
        .where(Revision.user_id.in_(user_ids), Revision.action != "propose")).all())]
    human = [_HumanRevision(*r) for r in human]
    ids = sorted({r.label_id for r in human})
    revisions = [EffortRevision(r.label_id, r.version, name(r.user_id), r.action, r.created_at) for r in human]
    labels = []
    for chunk in _chunks(ids):
        for label_id, version, created, after in session.execute(
                select(Revision.label_id, Revision.version, Revision.created_at, Revision.after)
                .where(Revision.label_id.in_(chunk), Revision.action == "propose").order_by(Revision.id)):
            revisions.append(EffortRevision(label_id, version, None, "propose", created, after))
        for row, vid, index in session.execute(
                select(Label, Frame.video_id, Frame.index).join(Frame, Frame.id == Label.frame_id)
                .where(Label.id.in_(chunk), Label.lane < GOLD_LANE_OFFSET)  # gold lanes are scored apart (review.gold)
                .order_by(Label.id)):
            rec = record_from_row(row)
            labels.append(EffortLabel(row.id, vname[vid], row.frame_id, int(index), row.lane, row.tool, row.status,
                                      rec.rle, rec.tip_xy))
    # the other tool of each frame and lane decides whether the frame is done
    pairs = {(lab.frame_id, lab.lane) for lab in labels}
    seen = {lab.label_id for lab in labels}
    where = {lab.frame_id: (lab.video, lab.frame_index) for lab in labels}
    for chunk in _chunks(sorted({f for f, _lane in pairs})):
        for row in session.execute(select(Label.id, Label.frame_id, Label.lane, Label.tool, Label.status)
                                   .where(Label.frame_id.in_(chunk)).order_by(Label.id)):
            if row.id not in seen and (row.frame_id, row.lane) in pairs:
                video, index = where[row.frame_id]
                labels.append(EffortLabel(row.id, video, row.frame_id, index, row.lane, row.tool, row.status, {}, None))
    return labels, [r for r in revisions if r.label_id in seen]


def load_facts(session: Session) -> dict[str, Any]:
    """Everything the report needs, as plain facts (one read transaction).

    Only what a person did is read: labels with a human status (the index on status finds
    them; a proposed label is neither done nor counted anywhere), their frames, the sampler's
    selections, the active assignments, and the revisions people made.
    """
    videos = {v.id: v for v in session.scalars(select(Video).order_by(Video.id))}
    vname = {vid: v.name for vid, v in videos.items()}
    users = {u.id: u for u in session.scalars(select(User).order_by(User.id))}
    name = lambda uid: users[uid].name if uid in users else None  # noqa: E731
    labels = [
        LabelFact(vname[vid], f, tool, lane, status, name(author))
        for f, vid, tool, lane, status, author in session.execute(
            select(Label.frame_id, Frame.video_id, Label.tool, Label.lane, Label.status, Label.author_id)
            .join(Frame, Frame.id == Label.frame_id)
            .where(Label.status.in_(LabelStatus.values(LabelStatus.HUMAN)))
            .where(Label.lane < GOLD_LANE_OFFSET)  # gold lanes are scored apart (review.gold)
            .order_by(Label.frame_id, Label.tool, Label.lane)
        )
    ]
    selected: dict[str, set[int]] = {}
    for frame_id, vid in session.execute(
            select(FrameSelection.frame_id, Frame.video_id).join(Frame, Frame.id == FrameSelection.frame_id)):
        selected.setdefault(vname[vid], set()).add(int(frame_id))
    assignments = [
        AssignmentFact(vname[a.video_id], name(a.user_id), a.lane)
        for a in session.scalars(select(Assignment).where(Assignment.active.is_(True)).order_by(Assignment.id))
        if a.user_id in users
    ]
    # an assigned video without a selection is annotated whole: its every frame is work
    whole = sorted({vid for vid, n in vname.items() if n in {a.video for a in assignments} and n not in selected})
    assigned_all: dict[str, set[int]] = {}
    for chunk in _chunks(whole):
        for fid, vid in session.execute(select(Frame.id, Frame.video_id).where(Frame.video_id.in_(chunk))):
            assigned_all.setdefault(vname[vid], set()).add(int(fid))
    # by person (the index on user_id, created_at: the machine's "propose" revisions stay
    # unread), then in the order they were made
    revisions = [
        RevisionFact(name(uid), vname[vid], f, action, created)
        for _id, uid, f, vid, action, created in sorted(session.execute(
            select(Revision.id, Revision.user_id, Label.frame_id, Frame.video_id, Revision.action,
                   Revision.created_at)
            .join(Label, Label.id == Revision.label_id)
            .join(Frame, Frame.id == Label.frame_id)
            .where(Revision.user_id.in_(list(users)), Revision.action != "propose")
        ).all())
    ]
    strata = _strata(session)
    stratum_of = {vname[v]: s for v, (s, _b) in strata.items()}
    human_rows = session.execute(  # a fixed order: PostgreSQL returns updated rows in no set order
        select(Label.__table__, Frame.video_id, Frame.index.label("frame_index"))
        .join(Frame, Frame.id == Label.frame_id)
        .where(Label.status.in_(LabelStatus.values(COMPARED)))
        .order_by(Label.frame_id, Label.tool, Label.lane)).all()
    record = {r.id: record_from_row(r) for r in human_rows}  # validated once, like every label read
    curated = [r for r in human_rows if r.lane == 0]
    first = _first_proposals(session, curated)
    proposers = dict(session.execute(select(Run.id, Run.proposer).order_by(Run.id)).all())
    corrections = []
    for r in curated:
        p = first.get(r.id)
        if p is None:
            continue  # drawn from scratch: there is no zero-shot label to compare with
        tip = p.get("tip_xy")
        video = vname[r.video_id]
        corrections.append(CorrectionFact(
            video=video, stratum=stratum_of.get(video, UNSAMPLED),
            proposer=proposers.get(p.get("run_id")) or p.get("source") or "?", resident=name(r.author_id),
            frame_id=r.frame_id, frame_index=r.frame_index, tool=r.tool, status=r.status,
            proposal_rle=p["rle"],
            proposal_tip_xy=tuple(tip) if tip is not None else None,
            human_rle=record[r.id].rle, human_tip_xy=record[r.id].tip_xy,
        ))
    lane0 = {(r.frame_id, r.tool): r for r in curated}
    agreements = []
    for r in human_rows:
        other = lane0.get((r.frame_id, r.tool))
        if r.lane != 1 or other is None or r.author_id is None or other.author_id in (None, r.author_id):
            continue
        agreements.append(AgreementFact(
            video=vname[r.video_id], frame_id=r.frame_id, frame_index=r.frame_index, tool=r.tool,
            user_a=name(other.author_id), user_b=name(r.author_id), rle_a=record[other.id].rle,
            rle_b=record[r.id].rle, tip_a_xy=record[other.id].tip_xy, tip_b_xy=record[r.id].tip_xy,
            difficult=frame_difficult((record[other.id], record[r.id])),
        ))
    effort_labels, effort_revisions = _effort_facts(session, vname, list(users), name)
    runs = {r.id: (r.proposer, dict(r.model_ids or {})) for r in session.scalars(select(Run).order_by(Run.id))}
    return {
        "effort_labels": effort_labels, "effort_revisions": effort_revisions, "runs": runs,
        "models": [m.to_dict() for m in list_models(session)],
        "videos": videos, "labels": labels, "selected": selected, "assigned_all": assigned_all,
        "assignments": assignments, "revisions": revisions, "strata": stratum_of,
        "corrections": corrections, "agreements": agreements,
        "residents": [u.name for u in users.values() if u.role == "resident" and u.active],
    }


def _totals(rows: Iterable[dict]) -> dict[str, Any]:
    rows = list(rows)
    keys = ("frames", "labels", "to_do", *STATUS_COLUMNS, "frames_done")
    out = {k: sum(r[k] for r in rows) for k in keys}
    done = out["labels"] - out["to_do"]
    out["videos"] = len(rows)
    out["done_pct"] = round(100.0 * done / out["labels"], 2) if out["labels"] else 0.0
    return out


def origin_from_runs(runs: dict[int, tuple[str, dict[str, Any]]]) -> Any:
    """``proposal payload -> Origin``: proposer and model from the proposal's run."""

    def origin_of(proposal: dict[str, Any] | None) -> Origin:
        if proposal is None:
            return Origin(SCRATCH)
        run_id = proposal.get("run_id")
        proposer, model_ids = runs.get(run_id, (None, {}))
        model = model_ids.get("model_id", (proposal.get("flags") or {}).get("model_id"))
        return Origin(proposer or proposal.get("source") or "?", run_id, int(model) if model is not None else None)

    return origin_of


def model_rows(models: list[dict[str, Any]], by_model: list[dict]) -> list[dict]:
    """The Models view: per registered model, what it was trained on, its held-out score and,
    once people corrected its proposals, how much work they left (effort ``by_model``)."""
    effort = {r["model"]: r for r in by_model}
    rows = []
    for m in models:
        t, v, e = m.get("train_labels") or {}, m.get("validation") or {}, effort.get(m["id"], {})
        seen, unseen = v.get("seen") or {}, v.get("unseen") or {}
        rows.append({
            "model": m["id"], "name": m["name"], "kind": m["kind"], "created_at": m["created_at"],
            "train_frames": t.get("frames"), "train_videos": len(t.get("videos") or []),
            "val_frames": seen.get("frames"), "val_iou": seen.get("iou_median"), "val_tip_px": seen.get("tip_px_median"),
            "unseen_frames": unseen.get("frames"), "unseen_iou": unseen.get("iou_median"),
            "unseen_tip_px": unseen.get("tip_px_median"),
            "corrected": e.get("accepted", 0), "unmodified_pct": e.get("unmodified_pct"),
            "median_correction_iou": e.get("median_correction_iou"), "edits_per_label": e.get("edits_per_label"),
            "active_s_per_frame": e.get("active_s_per_frame"),
        })
    return rows


def facts_to_report(facts: dict[str, Any], *, now: datetime | None = None,
                    include_difficult: bool = False) -> dict[str, Any]:
    """The report dict from :func:`load_facts` output (pure); agreement leaves out frames flagged
    difficult unless ``include_difficult``."""
    work = work_sets(facts["selected"], facts["assigned_all"], facts["labels"])
    by_name = {v.name: v for v in facts["videos"].values()}
    assigned = {}
    for a in facts["assignments"]:
        if a.lane == 0:
            assigned.setdefault(a.video, []).append(a.user)
    videos = [
        {**row, "stratum": facts["strata"].get(row["video"], UNSAMPLED), "split": by_name[row["video"]].split,
         "assigned": ", ".join(sorted(assigned.get(row["video"], []))) or None}
        for row in video_progress(work, facts["labels"])
    ]
    hours = throughput(facts["revisions"])
    rates = throughput_summary(hours)
    residents = resident_progress(facts["assignments"], work, facts["labels"], users=facts["residents"], rates=rates)
    corrections = corrections_to_rows(facts["corrections"])
    agreements = agreements_to_rows(facts["agreements"], include_difficult=include_difficult)
    left_out = sum(1 for f in facts["agreements"] if f.difficult) if not include_difficult else 0
    effort = effort_report(label_rows(facts["effort_labels"], facts["effort_revisions"], origin_from_runs(facts["runs"])))
    return {
        "generated_at": (now or datetime.now(UTC)).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "totals": _totals(videos),
        "videos": videos,
        "residents": residents,
        "throughput": hours,
        "quality": {
            "overall": summarise(corrections, None),
            "by_video": summarise(corrections, "video"),
            "by_stratum": summarise(corrections, "stratum"),
            "by_proposer": summarise(corrections, "proposer"),
            "by_resident": summarise(corrections, "resident"),
        },
        "agreement": {
            "overall": summarise(agreements, None),
            "by_pair": summarise(agreements, "pair"),
            "by_video": summarise(agreements, "video"),
            "difficult_left_out": left_out,
        },
        "effort": effort,
        "models": model_rows(facts["models"], effort["by_model"]),
        "corrections": corrections,
        "agreements": agreements,
    }


def build_report(store: Store, *, now: datetime | None = None, include_difficult: bool = False) -> dict[str, Any]:
    """Read the store and build the lead's report."""
    return facts_to_report(store.read(load_facts), now=now, include_difficult=include_difficult)
