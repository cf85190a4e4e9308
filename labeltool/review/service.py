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

import gc
from collections.abc import Iterable
from datetime import datetime
from typing import Any, NamedTuple

from sqlalchemy import select
from sqlalchemy.orm import Session

from labeltool.curate.users import GOLD_LANE_OFFSET
from labeltool.masks import rle_iou
from labeltool.record import DIFFICULT, LabelStatus
from labeltool.review.effort import LabelFact as EffortLabel, RevisionFact as EffortRevision, worked_from
from labeltool.review.memo import IouMemo, PairKey
from labeltool.review.progress import AssignmentFact, LabelFact, RevisionFact
from labeltool.review.quality import COMPARED, AgreementFact, CorrectionFact
from labeltool.review.report import UNSAMPLED, facts_to_report
from labeltool.store import Store
from labeltool.store.db import id_chunks as _chunks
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

__all__ = ["build_report", "facts_to_report", "load_facts"]


def _strata(session: Session) -> dict[int, tuple[str, str | None]]:
    """``video_id -> (stratum, batch)`` of the latest decision that picked it."""
    out: dict[int, tuple[str, str | None]] = {}
    for d in session.scalars(select(SamplingDecision).order_by(SamplingDecision.id)):
        if d.picked:
            out[d.video_id] = (d.stratum, d.batch)
    return out


class _Light(NamedTuple):
    """A label without its mask: what the report needs besides the IoUs."""

    id: int
    frame_id: int
    tool: str
    lane: int
    status: str
    author_id: int | None
    version: int
    updated_at: Any
    tip_x: float | None
    tip_y: float | None
    difficult: bool | None
    video_id: int
    frame_index: int

    @property
    def key(self) -> tuple:
        return (self.id, self.version, self.updated_at)

    @property
    def tip_xy(self) -> tuple[float, float] | None:
        return (self.tip_x, self.tip_y) if self.tip_x is not None and self.tip_y is not None else None


_LIGHT = (Label.id, Label.frame_id, Label.tool, Label.lane, Label.status, Label.author_id, Label.version,
          Label.updated_at, Label.tip_x, Label.tip_y,
          Label.flags[DIFFICULT].as_boolean(), Frame.video_id, Frame.index)


def _light_labels(session: Session, *where: Any) -> list[_Light]:
    q = select(*_LIGHT).join(Frame, Frame.id == Label.frame_id).where(*where)
    return [_Light(*r) for r in session.execute(q.order_by(Label.frame_id, Label.tool, Label.lane))]


def _payload_facts(column: Any) -> tuple:
    """What the report reads of a proposal payload without its mask: run, source, model, tip
    (scalars extracted by the database: no payload is parsed here)."""
    return (column["run_id"].as_integer(), column["source"].as_string(), column[("flags", "model_id")].as_string(),
            column[("tip_xy", 0)].as_float(), column[("tip_xy", 1)].as_float())


def _proposal(key: tuple[str, int], run_id: Any, source: Any, model_id: Any, tip_x: Any, tip_y: Any) -> dict[str, Any]:
    return {"key": key, "run_id": run_id, "source": source,
            "tip_xy": [tip_x, tip_y] if tip_x is not None and tip_y is not None else None,
            "flags": {"model_id": model_id} if model_id is not None else {}}


def _propose_revisions(session: Session, label_ids: Iterable[int],
                       memo: IouMemo) -> list[tuple[int, int, Any, dict[str, Any]]]:
    """``(label_id, version, created_at, proposal)`` of the labels' ``propose`` revisions, oldest
    first. The payload's mask is not read (it is named by its revision id), and its other facts
    only where the memo lacks them (revisions never change)."""
    rows = []
    for chunk in _chunks(set(label_ids)):
        rows += session.execute(
            select(Revision.id, Revision.label_id, Revision.version, Revision.created_at)
            .where(Revision.label_id.in_(chunk), Revision.action == "propose").order_by(Revision.id)).all()
    missing = memo.proposals_missing(("r", rid) for rid, *_ in rows)
    found = {}
    for chunk in _chunks([rid for _r, rid in missing]):
        q = select(Revision.id, *_payload_facts(Revision.after)).where(Revision.id.in_(chunk))
        found.update({("r", rid): _proposal(("r", rid), *facts) for rid, *facts in session.execute(q)})
    memo.put_proposals(found)
    return [(label_id, version, created, memo.proposal(("r", rid))) for rid, label_id, version, created in rows]


def _first_proposals(session: Session, rows: list[_Light], propose: list[tuple]) -> dict[int, dict[str, Any]]:
    """``label_id -> proposal`` the label started from: its first ``propose`` revision, else the
    earliest stored proposal for that frame and tool."""
    out: dict[int, dict[str, Any]] = {}
    for label_id, _version, _created, proposal in sorted(propose, key=lambda p: (p[0], p[1])):
        out.setdefault(label_id, proposal)
    missing = [r for r in rows if r.id not in out]
    by_frame_tool = {(r.frame_id, r.tool): r.id for r in missing}
    for chunk in _chunks({r.frame_id for r in missing}):
        q = (select(Proposal.id, Proposal.frame_id, Proposal.tool, *_payload_facts(Proposal.payload))
             .where(Proposal.frame_id.in_(chunk)).order_by(Proposal.id))
        for pid, frame_id, tool, *facts in session.execute(q):
            label_id = by_frame_tool.get((frame_id, tool))
            if label_id is not None:
                out.setdefault(label_id, _proposal(("p", pid), *facts))
    return out


def _masks(session: Session, keys: Iterable[Any]) -> dict[Any, dict[str, Any]]:
    """The RLE of each key: a label's current mask, a ``propose`` revision's or a proposal's."""
    keys = set(keys)
    by_kind: dict[Any, dict[int, Any]] = {"label": {}, "r": {}, "p": {}}
    for k in keys:
        by_kind["label" if isinstance(k[0], int) else k[0]][k[0] if isinstance(k[0], int) else k[1]] = k
    out: dict[Any, dict[str, Any]] = {}
    for kind, table, column in (("label", None, None), ("r", Revision, Revision.after), ("p", Proposal, Proposal.payload)):
        wanted = by_kind[kind]
        for chunk in _chunks(wanted):
            if table is None:
                q = select(Label.id, Label.height, Label.width, Label.rle_counts).where(Label.id.in_(chunk))
                rows = [(i, [h, w], c) for i, h, w, c in session.execute(q)]
            else:
                q = select(table.id, column[("rle", "size")], column[("rle", "counts")].as_string()).where(
                    table.id.in_(chunk))
                rows = list(session.execute(q))
            for i, size, counts in rows:
                out[wanted[i]] = {"size": list(size), "counts": counts}
    return out


def _fill(session: Session, memo: IouMemo, pairs: list[PairKey]) -> None:
    """Compute (and keep) the IoU of every pair the memo does not know yet."""
    todo = memo.missing(pairs)
    if todo:
        rle = _masks(session, {k for pair in todo for k in pair})
        memo.fill(todo, lambda pair: _iou(rle[pair[0]], rle[pair[1]]))


def _iou(a: dict[str, Any], b: dict[str, Any]) -> float:
    """:func:`labeltool.masks.rle_iou`, with the same RLE (a proposal accepted as it was) known to be 1.0."""
    return 1.0 if a["counts"] == b["counts"] and list(a["size"]) == list(b["size"]) else rle_iou(a, b)


class _HumanRevision(NamedTuple):
    id: int
    label_id: int
    version: int
    user_id: int
    action: str
    created_at: datetime
    frame_id: int
    video_id: int


def _human_revisions(session: Session, user_ids: list[int]) -> list[_HumanRevision]:
    """People's revisions (the index on user_id, created_at: the machine's ``propose`` revisions
    stay unread), in the order they were made."""
    return sorted(_HumanRevision(*r) for r in session.execute(
        select(Revision.id, Revision.label_id, Revision.version, Revision.user_id, Revision.action,
               Revision.created_at, Label.frame_id, Frame.video_id)
        .join(Label, Label.id == Revision.label_id).join(Frame, Frame.id == Label.frame_id)
        .where(Revision.user_id.in_(user_ids), Revision.action != "propose")))


def _effort_facts(session: Session, vname: dict[int, str], human: list[_HumanRevision], name: Any,
                  propose: list[tuple], known: dict[int, _Light]) -> tuple[list[EffortLabel], list[EffortRevision],
                                                                      list[tuple]]:
    """Every label a person changed, with its whole revision history; and the (label, proposal)
    pairs whose IoU the effort needs: accepted labels against the proposal worked from
    (``known``: labels read already, by id; lanes 0 and 1)."""
    revisions = [EffortRevision(r.label_id, r.version, name(r.user_id), r.action, r.created_at) for r in human]
    ids = {r.label_id for r in human}
    revisions += [EffortRevision(label_id, version, None, "propose", created, proposal)
                  for label_id, version, created, proposal in propose if label_id in ids]
    rows = [known[i] for i in ids if i in known] + [r for chunk in _chunks(ids - set(known)) for r in _light_labels(
        session, Label.id.in_(chunk), Label.lane < GOLD_LANE_OFFSET)]  # gold lanes are scored apart (review.gold)
    rows.sort(key=lambda r: r.id)
    labels = [EffortLabel(r.id, vname[r.video_id], r.frame_id, int(r.frame_index), r.lane, r.tool, r.status, {},
                          r.tip_xy) for r in rows]
    by_label: dict[int, list[EffortRevision]] = {}
    for rev in revisions:
        by_label.setdefault(rev.label_id, []).append(rev)
    pairs = []
    for r in rows:
        proposal = worked_from(by_label.get(r.id, []))
        if r.status in LabelStatus.EXPORTABLE and proposal is not None:
            pairs.append((r.id, (r.key, proposal["key"])))
    # the other tool of each frame and lane decides whether the frame is done
    pairs_fl = {(lab.frame_id, lab.lane) for lab in labels}
    seen = {lab.label_id for lab in labels}
    where = {lab.frame_id: (lab.video, lab.frame_index) for lab in labels}
    for chunk in _chunks({f for f, _lane in pairs_fl}):
        for row in session.execute(select(Label.id, Label.frame_id, Label.lane, Label.tool, Label.status)
                                   .where(Label.frame_id.in_(chunk)).order_by(Label.id)):
            if row.id not in seen and (row.frame_id, row.lane) in pairs_fl:
                video, index = where[row.frame_id]
                labels.append(EffortLabel(row.id, video, row.frame_id, index, row.lane, row.tool, row.status, {}, None))
    return labels, [r for r in revisions if r.label_id in seen], pairs


def load_facts(session: Session, memo: IouMemo | None = None) -> dict[str, Any]:
    """Everything the report needs, as plain facts (one read transaction).

    Only what a person did is read: labels with a human status (the index on status finds
    them; a proposed label is neither done nor counted anywhere), their frames, the sampler's
    selections, the active assignments, and the revisions people made. Masks are read only
    for the IoUs ``memo`` does not know yet (a fresh memo: all of them), and each is read once.
    """
    memo = memo if memo is not None else IouMemo()
    videos = {v.id: v for v in session.scalars(select(Video).order_by(Video.id))}
    vname = {vid: v.name for vid, v in videos.items()}
    users = {u.id: u for u in session.scalars(select(User).order_by(User.id))}
    name = {uid: u.name for uid, u in users.items()}.get  # a user id (or None) -> name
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
    human = _human_revisions(session, list(users))
    revisions = [RevisionFact(name(r.user_id), vname[r.video_id], r.frame_id, r.action, r.created_at) for r in human]
    strata = _strata(session)
    stratum_of = {vname[v]: s for v, (s, _b) in strata.items()}
    compared = _light_labels(session, Label.status.in_(LabelStatus.values(COMPARED)), Label.lane.in_((0, 1)))
    curated = [r for r in compared if r.lane == 0]
    propose = _propose_revisions(session, {r.id for r in curated} | {r.label_id for r in human}, memo)
    first = _first_proposals(session, curated, propose)
    lane0 = {(r.frame_id, r.tool): r for r in curated}
    twice = [(r, lane0[(r.frame_id, r.tool)]) for r in compared if r.lane == 1 and (r.frame_id, r.tool) in lane0
             and r.author_id is not None and lane0[(r.frame_id, r.tool)].author_id not in (None, r.author_id)]
    effort_labels, effort_revisions, effort_pairs = _effort_facts(session, vname, human, name, propose,
                                                                     {r.id: r for r in compared})
    pairs = ([(r.key, first[r.id]["key"]) for r in curated if r.id in first] + [(b.key, a.key) for b, a in twice]
             + [pair for _id, pair in effort_pairs])
    _fill(session, memo, pairs)
    memo.keep_only(pairs, [p["key"] for *_r, p in propose])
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
            proposal_rle=None, proposal_tip_xy=tuple(tip) if tip is not None else None,
            human_rle=None, human_tip_xy=r.tip_xy, iou=memo.get((r.key, p["key"])),
        ))
    agreements = [AgreementFact(
        video=vname[b.video_id], frame_id=b.frame_id, frame_index=b.frame_index, tool=b.tool,
        user_a=name(a.author_id), user_b=name(b.author_id), rle_a=None, rle_b=None, tip_a_xy=a.tip_xy,
        tip_b_xy=b.tip_xy, difficult=bool(a.difficult or b.difficult), iou=memo.get((b.key, a.key)),
    ) for b, a in twice]
    runs = {r.id: (r.proposer, dict(r.model_ids or {})) for r in session.scalars(select(Run).order_by(Run.id))}
    return {
        "effort_labels": effort_labels, "effort_revisions": effort_revisions, "runs": runs,
        "effort_ious": {(label_id, pair[1]): memo.get(pair) for label_id, pair in effort_pairs},
        "models": [m.to_dict() for m in list_models(session)],
        "videos": videos, "labels": labels, "selected": selected, "assigned_all": assigned_all,
        "assignments": assignments, "revisions": revisions, "strata": stratum_of,
        "corrections": corrections, "agreements": agreements,
        "residents": [u.name for u in users.values() if u.role == "resident" and u.active],
    }


def build_report(store: Store, *, now: datetime | None = None, include_difficult: bool = False,
                 memo: IouMemo | None = None) -> dict[str, Any]:
    """Read the store and build the lead's report (``memo``: the IoUs of earlier reports of this
    store, kept by a long-lived caller such as the dashboard; ``None``: a cold report).

    The cyclic garbage collector is paused while it runs: the report makes ~10^6 small objects
    and no cycles, and each collection it set off would walk the whole heap of the process
    (measured at 39 videos: 15-20 % of the report's CPU time in a small process; the UI
    server's heap is larger)."""
    paused = gc.isenabled()
    gc.disable()
    try:
        return facts_to_report(store.read(lambda s: load_facts(s, memo)), now=now, include_difficult=include_difficult)
    finally:
        if paused:
            gc.enable()
