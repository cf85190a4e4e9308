"""``labeltool sample``: read the store, plan the stratified sample, write every decision.

:func:`plan_sample` only reads: videos, human labels (to exclude annotated videos), earlier
picks, and the latest proposal per frame and tool (its score and flags) for the zero-shot
difficulty. :func:`write_plan` stores one ``SamplingDecision`` per video considered (picked
or not, excluded ones included, each with its stratum and a reason dict), one
``FrameSelection`` per frame to annotate, and sets ``Video.split`` of the picked videos.
:func:`run_sample` does both inside one write transaction, so a sample is all or nothing.
"""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from labeltool.record import LabelStatus
from labeltool.sample.allocate import Candidate, pick_videos, split_videos
from labeltool.sample.frames import FramePick, pick_frames
from labeltool.sample.plan import (
    SampleError,
    SampleOptions,
    SamplePlan,
    VideoDecision,
    default_batch_name,
)
from labeltool.sample.strata import (
    FACTORS,
    ProposalSignal,
    choose_levels,
    quantile_bins,
    signals_to_difficulty,
    signals_to_frame_difficulty,
    stratum_key,
)
from labeltool.store import Store
from labeltool.store.models import Frame, FrameSelection, Label, Proposal, Run, SamplingDecision, Video
from labeltool.store.runs import runs_of


# -- reads ----------------------------------------------------------------------------------
def human_label_counts(session: Session) -> dict[int, int]:
    """``video_id -> labels with a human status`` (any lane)."""
    rows = session.execute(
        select(Frame.video_id, func.count())
        .join(Label, Label.frame_id == Frame.id)
        .where(Label.status.in_(LabelStatus.values(LabelStatus.HUMAN)))
        .group_by(Frame.video_id)
    ).all()
    return {int(v): int(c) for v, c in rows}


def picked_batches(session: Session) -> dict[int, str]:
    """``video_id -> batch`` of the latest earlier batch that picked it."""
    rows = session.execute(
        select(SamplingDecision.video_id, SamplingDecision.batch)
        .where(SamplingDecision.picked.is_(True)).order_by(SamplingDecision.id)
    ).all()
    return {int(v): b for v, b in rows}


def load_proposal_signals(
    session: Session, video_ids: list[int], *, proposer: str | None = None, run_ids: list[int] | None = None,
    progress: bool = False,
) -> dict[int, list[ProposalSignal]]:
    """The latest proposal per (frame, tool) of each video (of ``proposer``, or of the runs
    ``run_ids``, when given), as difficulty signals.

    Only the score and the payload's ``flags`` are read (not the masks), one video at a time.
    """
    out: dict[int, list[ProposalSignal]] = {}
    for vid in _progress(list(video_ids), progress, "difficulty"):
        q = (
            select(Frame.index, Proposal.tool, Proposal.score, Proposal.payload["flags"])
            .join(Frame, Frame.id == Proposal.frame_id)
            .where(Frame.video_id == vid)
            .order_by(Proposal.id)
        )
        if proposer is not None:
            q = q.join(Run, Run.id == Proposal.run_id).where(Run.proposer == proposer)
        if run_ids is not None:
            q = q.where(Proposal.run_id.in_(run_ids))
        latest: dict[tuple[int, str], ProposalSignal] = {}
        for index, tool, score, flags in session.execute(q):
            latest[(index, tool)] = ProposalSignal.from_flags(
                frame_index=index, tool=tool, score=score, flags=flags if isinstance(flags, dict) else {}
            )
        out[vid] = [latest[k] for k in sorted(latest)]
    return out


def _exclusions(session: Session, videos: list[Video], options: SampleOptions) -> dict[int, str]:
    names = {v.name for v in videos} | {v.trial for v in videos if v.trial}
    unknown = [n for n in options.exclude if n not in names]
    if unknown:
        raise SampleError(
            f"--exclude names no video in the store: {', '.join(unknown)}; "
            "see `labeltool status` for video names"
        )
    asked = set(options.exclude)
    human = human_label_counts(session)
    earlier = {} if options.include_picked else picked_batches(session)
    out: dict[int, str] = {}
    for v in videos:
        if v.name in asked or (v.trial and v.trial in asked):
            out[v.id] = "excluded by --exclude"
        elif v.id in human:
            out[v.id] = f"already annotated ({human[v.id]} human labels)"
        elif v.id in earlier:
            out[v.id] = f"picked by earlier batch {earlier[v.id]} (use --include-picked to reconsider)"
    return out


# -- planning -------------------------------------------------------------------------------
def plan_sample(session: Session, options: SampleOptions, *, progress: bool = False) -> SamplePlan:
    """Decide the sample (reads only)."""
    options.check()
    videos = list(session.scalars(select(Video).order_by(Video.name)))
    excluded = _exclusions(session, videos, options)
    n_pool = len(videos) - len(excluded)
    if options.n > n_pool:
        raise SampleError(
            f"asked for {options.n} videos but only {n_pool} can be sampled ({len(videos)} in "
            f"the store, {len(excluded)} excluded: annotated, picked before or --exclude); "
            "lower --n or ingest more videos"
        )
    signals = load_proposal_signals(session, [v.id for v in videos], proposer=options.proposer, progress=progress)
    decisions = {
        v.name: VideoDecision(
            video_id=v.id, name=v.name, skill=v.skill_level, surgeon=v.surgeon,
            frame_count=v.frame_count, difficulty=signals_to_difficulty(signals[v.id]),
            excluded=excluded.get(v.id),
        )
        for v in videos
    }
    pool = [d for d in decisions.values() if d.excluded is None]
    bins, edges = quantile_bins({d.name: d.difficulty.value for d in pool}, options.n_bins)
    for d in pool:
        d.bin = bins[d.name]
    facts = [(d.skill, d.surgeon, d.bin) for d in pool]
    levels = options.levels if options.levels is not None else choose_levels(facts, options.n)
    key = lambda d, lv: stratum_key(skill=d.skill, surgeon=d.surgeon, bin=d.bin, levels=lv)  # noqa: E731
    for d in pool:
        d.stratum = key(d, levels)
    picks = pick_videos(
        [Candidate(d.name, d.stratum, _spread_key(d, levels)) for d in pool], options.n, seed=options.seed
    )
    chosen = [decisions[n] for n in picks.picked]
    split_levels = (
        choose_levels([(d.skill, d.surgeon, d.bin) for d in chosen], options.n_val)
        if options.n_val else ()
    )
    splits = split_videos(
        [Candidate(d.name, key(d, split_levels), _spread_key(d, split_levels)) for d in chosen], options.n_val,
        seed=options.seed,
    )
    common = {"levels": list(levels), "bin_edges": edges, "seed": options.seed}
    for d in pool:
        seats, size = picks.seats[d.stratum], picks.sizes[d.stratum]
        d.picked = d.name in splits
        d.reason = {
            **common, **d.difficulty.to_dict(), "bin": d.bin, "stratum_size": size,
            "stratum_seats": seats, "stratum_order": picks.rank[d.name],
        }
        if d.picked:
            d.split = splits[d.name]
            d.reason["split_stratum"] = key(d, split_levels)
            d.reason["pick_order"] = picks.picked.index(d.name) + 1
            d.reason["why"] = (
                f"picked ({d.split}): stratum {d.stratum} gives {seats} seat(s) to {size} candidates"
            )
        else:
            d.reason["why"] = f"not picked: stratum {d.stratum} gives {seats} seat(s) to {size} candidates"
    for d in decisions.values():
        if d.excluded is not None:
            d.reason = {**common, **d.difficulty.to_dict(), "why": d.excluded}
    for d in chosen:
        d.frames = pick_frames(
            d.frame_count, signals_to_frame_difficulty(signals[d.video_id]),
            cap=options.frames_per_video, hard_fraction=options.hard_fraction,
        )
        d.reason["frames_selected"] = len(d.frames)
        d.reason["hard_frames"] = sum(f.reason == "hard" for f in d.frames)
    return SamplePlan(
        batch=options.batch or default_batch_name(options.seed), options=options,
        levels=tuple(levels), split_levels=tuple(split_levels), bin_edges=edges,
        seats=picks.seats, decisions=list(decisions.values()),
    )


def _spread_key(d: VideoDecision, levels: tuple[str, ...]) -> tuple[str, ...]:
    """The factors the stratum key leaves out, spread round-robin inside a stratum."""
    value = {"skill": d.skill or "?", "surgeon": d.surgeon or "?", "difficulty": d.bin}
    return tuple(value[f] for f in FACTORS if f not in levels)


def _progress(items: list, enabled: bool, desc: str):  # list or tqdm
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit="video", leave=False)


# -- writes ---------------------------------------------------------------------------------
def check_new_batch(session: Session, batch: str) -> None:
    used = session.scalar(select(SamplingDecision.id).where(SamplingDecision.batch == batch).limit(1)) or \
        session.scalar(select(FrameSelection.id).where(FrameSelection.batch == batch).limit(1))
    if used:
        raise SampleError(f"sampling batch {batch!r} already exists; choose another --batch")


def frame_ids_by_index(session: Session, video_id: int) -> dict[int, int]:
    """``{stored index: frame_id}`` of a video's frames."""
    return {int(i): int(f) for i, f in session.execute(select(Frame.index, Frame.id).where(Frame.video_id == video_id))}


def write_plan(session: Session, plan: SamplePlan) -> None:
    """Store the plan's decisions, frame selections and splits (caller owns the transaction)."""
    check_new_batch(session, plan.batch)
    for d in plan.decisions:
        session.add(
            SamplingDecision(
                batch=plan.batch, video_id=d.video_id, picked=d.picked, split=d.split,
                stratum=d.stratum, reason=d.reason, seed=plan.options.seed,
            )
        )
    for d in plan.picked:
        write_frame_selections(session, plan.batch, d.video_id, d.frames, check=False)
        session.get(Video, d.video_id).split = d.split
    session.flush()


def write_frame_selections(session: Session, batch: str, video_id: int, picks: list[FramePick], *,
                           check: bool = True) -> None:
    """One ``FrameSelection`` of ``batch`` per pick (``check``: refuse a batch name used before)."""
    if check:
        check_new_batch(session, batch)
    ids = frame_ids_by_index(session, video_id)
    session.add_all(FrameSelection(batch=batch, frame_id=ids[f.frame_index], reason=f.reason, difficulty=f.difficulty)
                    for f in picks if f.frame_index in ids)
    session.flush()


# -- reads for --rank uncertainty -----------------------------------------------------------
def model_run_ids(session: Session, model_id: int, kind: str) -> list[int]:
    """Runs that proposed with the registered model ``model_id`` (of proposer ``kind``), oldest first."""
    entry = f"model:{model_id}"
    return sorted(r.id for r in runs_of(session, kind) if ((r.model_ids or {}).get(kind) or {}).get("id") == entry)


def lane_statuses(session: Session, video_id: int, lane: int = 0) -> dict[int, dict[str, str]]:
    """``{stored index: {tool: status}}`` of a video's current labels in ``lane``."""
    out: dict[int, dict[str, str]] = {}
    rows = session.execute(select(Frame.index, Label.tool, Label.status).join(Frame, Frame.id == Label.frame_id)
                           .where(Frame.video_id == video_id, Label.lane == lane))
    for index, tool, status in rows:
        out.setdefault(int(index), {})[tool] = status
    return out


def run_sample(store: Store, options: SampleOptions, *, dry_run: bool = False, progress: bool = False) -> SamplePlan:
    """Plan (and unless ``dry_run``, store) a sample in one transaction."""
    if dry_run:
        return store.read(lambda s: plan_sample(s, options, progress=progress))

    def work(session: Session) -> SamplePlan:
        plan = plan_sample(session, options, progress=progress)
        write_plan(session, plan)
        return plan

    return store.write(work)


def latest_decisions(session: Session, batch: str | None = None) -> dict[int, SamplingDecision]:
    """``video_id -> its latest sampling decision`` (of ``batch``, when given)."""
    q = select(SamplingDecision).order_by(SamplingDecision.id)
    if batch is not None:
        q = q.where(SamplingDecision.batch == batch)
    return {d.video_id: d for d in session.scalars(q)}


def picked_video_ids(session: Session) -> set[int]:
    """Videos whose latest sampling decision picked them (one query)."""
    latest = (
        select(SamplingDecision.video_id, func.max(SamplingDecision.id).label("last"))
        .group_by(SamplingDecision.video_id)
        .subquery()
    )
    rows = session.execute(
        select(SamplingDecision.video_id).join(latest, SamplingDecision.id == latest.c.last)
        .where(SamplingDecision.picked.is_(True))
    ).all()
    return {int(r[0]) for r in rows}


def selected_frame_count(session: Session, batch: str, video_id: int) -> int:
    """Frames of ``video_id`` that sampling batch ``batch`` selected."""
    return int(session.scalar(
        select(func.count()).select_from(FrameSelection)
        .join(Frame, Frame.id == FrameSelection.frame_id)
        .where(FrameSelection.batch == batch, Frame.video_id == video_id)
    ) or 0)


def latest_batch(session: Session) -> str | None:
    """The most recent sampling batch (by decision id), or ``None``."""
    return session.scalar(select(SamplingDecision.batch).order_by(SamplingDecision.id.desc()).limit(1))
