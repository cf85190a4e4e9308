"""The lead's report from plain facts (pure): what :func:`labeltool.review.service.load_facts`
reads becomes the one JSON-safe dict ``labeltool progress --json`` prints and the dashboard shows."""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime
from typing import Any

from labeltool.review.effort import SCRATCH, Origin, effort_report, label_rows
from labeltool.review.progress import (
    STATUS_COLUMNS,
    resident_progress,
    throughput,
    throughput_summary,
    video_progress,
    work_sets,
)
from labeltool.review.quality import agreements_to_rows, corrections_to_rows, summarise

UNSAMPLED = "unsampled"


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
    ious = facts.get("effort_ious")  # label_id, proposal key -> IoU, when the reads computed them
    iou_of = (lambda lab, proposal: ious[(lab.label_id, proposal["key"])]) if ious is not None else None
    effort = effort_report(label_rows(facts["effort_labels"], facts["effort_revisions"], origin_from_runs(facts["runs"]),
                                      iou_of))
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
