"""`labeltool sample`, `assign`, `progress`: what to annotate, who does it, how it goes."""

from __future__ import annotations

import json
from pathlib import Path

import click

from labeltool.commands.base import StoreRef, cli, pass_store


def _split_names(values: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(n.strip() for v in values for n in v.split(",") if n.strip())


def _echo_table(rows: list[dict], columns: list[str]) -> None:
    cells = [[("-" if r.get(c) is None else str(r.get(c))) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    click.echo("  ".join(c.ljust(w) for c, w in zip(columns, widths)).rstrip())
    for row in cells:
        click.echo("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip())


@cli.command()
@click.option("--n", "n", default=15, show_default=True, help="Videos to pick for annotation.")
@click.option("--val", "n_val", default=5, show_default=True, help="Of those, videos for validation.")
@click.option("--seed", default=0, show_default=True, help="Seed: the same seed gives the same sample.")
@click.option("--dry-run", is_flag=True, help="Print the decisions without writing anything.")
@click.option("--exclude", multiple=True, metavar="NAME[,NAME...]", help="Videos (or trials) to leave out; repeatable.")
@click.option("--bins", "n_bins", default=3, show_default=True, help="Difficulty quantile bins.")
@click.option("--strata", default="auto", show_default=True, help="'auto' or factors: skill,surgeon,difficulty.")
@click.option("--frames-per-video", type=int, default=None,
              help="Frames to annotate per video (0: all) [default: 100; with --rank uncertainty: 20].")
@click.option("--hard-fraction", default=0.3, show_default=True, help="Share of those frames picked as hardest.")
@click.option("--proposer", default=None, help="Use only this proposer's proposals for difficulty.")
@click.option("--include-picked", is_flag=True, help="Reconsider videos picked by an earlier batch.")
@click.option("--batch", default=None, help="Batch name (default: sample-s<seed>-<UTC time>).")
@click.option("--gold", "gold_share", default=None, metavar="PCT",
              help="Also mark this share of each video's frames gold (e.g. 10%), from frames with reference labels.")
@click.option("--rank", type=click.Choice(["strata", "uncertainty"]), default="strata", show_default=True,
              help="strata: pick videos and frames to annotate; uncertainty: pick the remaining frames the "
                   "latest model is least sure of.")
@click.option("--model", default=None, metavar="ID_OR_NAME", help="With --rank uncertainty: whose proposals "
              "(default: the latest registered model).")
@click.option("--videos", "videos", multiple=True, metavar="NAME[,NAME...]",
              help="With --rank uncertainty: only these videos (default: every video the model proposed for).")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@pass_store
def sample(ref: StoreRef, n: int, n_val: int, seed: int, dry_run: bool, exclude: tuple[str, ...],
           n_bins: int, strata: str, frames_per_video: int | None, hard_fraction: float, proposer: str | None,
           include_picked: bool, batch: str | None, gold_share: str | None, rank: str, model: str | None,
           videos: tuple[str, ...], as_json: bool) -> None:
    """Pick videos to annotate by strata (skill, surgeon, zero-shot difficulty) and split them, or
    (--rank uncertainty) the frames a trained model is least sure of."""
    from labeltool.sample import SampleOptions, run_sample
    from labeltool.sample.strata import parse_levels

    ctx = click.get_current_context()
    given = lambda name: ctx.get_parameter_source(name) is not click.core.ParameterSource.DEFAULT  # noqa: E731
    only = {"strata": ("n", "n_val", "seed", "exclude", "n_bins", "strata", "hard_fraction", "proposer",
                       "include_picked", "gold_share"), "uncertainty": ("model", "videos")}
    wrong = [name for name in only["uncertainty" if rank == "strata" else "strata"] if given(name)]
    if wrong:
        flag = "--" + wrong[0].replace("n_val", "val").replace("n_bins", "bins").replace("gold_share", "gold").replace("_", "-")
        raise click.UsageError(f"{flag} does not apply to --rank {rank}")
    if rank == "uncertainty":
        _sample_uncertainty(ref, model, _split_names(videos), frames_per_video, batch, dry_run, as_json)
        return
    frames_per_video = 100 if frames_per_video is None else frames_per_video

    try:
        levels = None if strata.strip() == "auto" else parse_levels(strata)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--strata") from None
    options = SampleOptions(
        n=n, n_val=n_val, seed=seed, exclude=_split_names(exclude), n_bins=n_bins, levels=levels,
        frames_per_video=frames_per_video or None, hard_fraction=hard_fraction, proposer=proposer,
        include_picked=include_picked, batch=batch,
    )
    share = None
    if gold_share is not None:
        from labeltool.commands.gold import parse_share

        share = parse_share(gold_share)
        if not 0.0 < share <= 0.5:
            raise click.BadParameter(f"the gold share lies in (0, 50%], got {gold_share}", param_hint="--gold")
    plan = run_sample(ref.get(), options, dry_run=dry_run, progress=not as_json)
    golden = _mark_gold(ref, share, seed) if share is not None and not dry_run else {}
    if as_json:
        click.echo(json.dumps({"batch": plan.batch, "dry_run": dry_run, "levels": list(plan.levels),
                               "split_levels": list(plan.split_levels), "bin_edges": plan.bin_edges,
                               "seats": plan.seats, "videos": plan.table(), "gold": golden}, indent=2))
        return
    _echo_table(plan.table(), ["video", "skill", "surgeon", "difficulty", "bin", "stratum", "decision",
                               "frames", "hard_frames", "why"])
    picked = plan.picked
    n_train = sum(d.split == "train" for d in picked)
    key = " x ".join(plan.levels) or "one stratum"
    click.echo(f"batch {plan.batch}: picked {len(picked)} ({n_train} train, {len(picked) - n_train} val) "
               f"over {sum(1 for v in plan.seats.values() if v)} strata ({key}); "
               f"difficulty bin edges {', '.join(f'{e:.3f}' for e in plan.bin_edges) or '-'}")
    click.echo("dry run: nothing written" if dry_run else
               f"wrote {len(plan.decisions)} decisions and {sum(len(d.frames) for d in picked)} frame selections")
    if share is not None and not dry_run:
        marked = sum(len(v) for v in golden.values())
        click.echo(f"gold: marked {marked} frame(s) in {len(golden)} video(s)"
                   + ("" if marked else ": no frame has accepted lane-0 labels for both tools yet (the reference)"))


def _mark_gold(ref: StoreRef, share: float, seed: int) -> dict[str, list[int]]:
    from labeltool.curate.gold import pick_gold

    return pick_gold(ref.get(), share, seed=seed)


def _sample_uncertainty(ref: StoreRef, model: str | None, videos: tuple[str, ...], frames_per_video: int | None,
                        batch: str | None, dry_run: bool, as_json: bool) -> None:
    from labeltool.sample.uncertainty import DEFAULT_FRAMES, UncertaintyOptions, run_uncertainty

    options = UncertaintyOptions(model=model, videos=videos, batch=batch,
                                 frames_per_video=DEFAULT_FRAMES if frames_per_video is None else frames_per_video)
    plan = run_uncertainty(ref.get(), options, dry_run=dry_run)
    if as_json:
        click.echo(json.dumps({"dry_run": dry_run, **plan.to_dict()}, indent=2))
        return
    _echo_table(plan.table(), ["video", "frames", "remaining", "ranked", "selected", "max_uncertainty",
                               "min_selected", "frames_selected", "why"])
    n = sum(len(v.picks) for v in plan.videos)
    click.echo(f"batch {plan.batch}: the {n} remaining frames model {plan.model.name!r} (id {plan.model.id}) is "
               f"least sure of, from runs {', '.join(map(str, plan.run_ids))}")
    click.echo("dry run: nothing written" if dry_run else
               f"wrote {n} frame selections; the work queue serves them first, most uncertain first")


@cli.command()
@click.option("--residents", default="", metavar="A,B,C", help="Users to spread the picked videos over.")
@click.option("--lane", default=0, show_default=True, help="0: curated labels; 1+: second annotations.")
@click.option("--batch", default=None, help="Only videos picked by this batch (default: every picked video).")
@click.option("--reassign", "video", default=None, metavar="VIDEO", help="Move one video to --to USER.")
@click.option("--to", "to_user", default=None, metavar="USER")
@pass_store
def assign(ref: StoreRef, residents: str, lane: int, batch: str | None, video: str | None, to_user: str | None) -> None:
    """Assign picked videos to residents, balanced by frames to annotate (or reassign one)."""
    from labeltool.sample import assign_videos, reassign_video

    if video is not None or to_user is not None:
        if not (video and to_user):
            raise click.UsageError("--reassign VIDEO needs --to USER (and --to needs --reassign)")
        old, new = ref.get().write(lambda s: reassign_video(s, video, to_user, lane=lane))
        click.echo(f"{video} lane {lane}: {old or 'nobody'} -> {new}")
        return
    result = ref.get().write(lambda s: assign_videos(s, _split_names((residents,)), lane=lane, batch=batch))
    _echo_table(result.rows(), ["video", "resident", "lane", "frames", "status"])
    loads = ", ".join(f"{who} {n}" for who, n in result.loads().items())
    click.echo(f"assigned {len(result.new)} videos, kept {len(result.kept)}; frames per resident: {loads}")


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="Print the whole report as JSON.")
@click.option("--csv", "csv_dir", type=click.Path(path_type=Path), default=None, help="Write every table as DIR/<table>.csv.")
@click.option("--charts", "charts_dir", type=click.Path(path_type=Path), default=None,
              help="Write the charts as DIR/<chart>.png.")
@click.option("--include-difficult", is_flag=True, help="Agreement over frames flagged difficult too.")
@pass_store
def progress(ref: StoreRef, as_json: bool, csv_dir: Path | None, charts_dir: Path | None,
             include_difficult: bool) -> None:
    """Annotation progress, throughput, label quality, inter-annotator agreement and effort."""
    from labeltool.review import build_report, save_report_csv

    report = build_report(ref.get(), include_difficult=include_difficult)
    written = save_report_csv(report, csv_dir) if csv_dir else []
    if charts_dir:
        from labeltool.review.charts import save_report_charts

        written += save_report_charts(report, charts_dir)
    if as_json:
        click.echo(json.dumps(report))  # one line: the C encoder (indent= falls back to Python's, 4x slower)
    else:
        t = report["totals"]
        click.echo(f"{t['videos']} videos, {t['frames_done']} / {t['frames']} frames done, {t['labels']} labels: "
                   f"{t['to_do']} to do ({t['corrected']} corrected, not yet accepted), {t['accepted']} accepted, "
                   f"{t['rejected']} rejected, {t['absent']} absent ({t['done_pct']}% done)")
        _echo_table(report["videos"], ["video", "stratum", "split", "assigned", "frames", "frames_done", "to_do",
                                       "corrected", "accepted", "rejected", "absent", "done_pct"])
        click.echo("")
        _echo_table(report["residents"], ["resident", "videos", "assigned_labels", "to_do", "corrected", "accepted",
                                          "rejected", "absent", "active_hours", "frames_per_hour"])
        click.echo("")
        click.echo("corrections (first proposal vs human label):")
        q = report["quality"]
        _echo_table(q["overall"] + [{**r, "group": f"proposer {r['proposer']}"} for r in q["by_proposer"]],
                    ["group", "n", "mean_iou", "median_iou", "mean_tip_px", "median_tip_px", "unchanged_pct"])
        click.echo("inter-annotator agreement (lane 0 vs lane 1):")
        a = report["agreement"]
        _echo_table(a["overall"] + [{**r, "group": r["pair"]} for r in a["by_pair"]],
                    ["group", "n", "mean_iou", "median_iou", "mean_tip_px", "median_tip_px"])
        click.echo("effort per proposer (edits per accepted label, active seconds per finished frame):")
        e = report["effort"]
        _echo_table(e["overall"] + [{**r, "group": r["proposer"]} for r in e["by_proposer"]]
                    + [{**r, "group": f"resident {r['resident']}"} for r in e["by_resident"]],
                    ["group", "accepted", "edits_per_label", "frames_done", "active_s_per_frame", "proposals",
                     "unmodified_pct", "median_correction_iou"])
    for path in written:
        click.echo(f"wrote {path}", err=True)
