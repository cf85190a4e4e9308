"""Sampler and lead report: coverage against simple random sampling, and timings.

A JIGSAWS-shaped store: 39 Suturing trials (surgeons B..I, 4-5 trials each, skill N/I/E as
in JIGSAWS), 300 stored frames each, one proposal per frame and tool whose score and flags
follow a per-video latent difficulty. Figures:

- strata covered (skill x difficulty, of 9) by 15 videos: stratified sampler vs simple random
  sampling of 15 of the 39 (mean over 200 seeds), and the same for surgeons (of 8) and for the
  skill levels in a 5-video validation split (of 3);
- time to plan a sample (dry run) vs reading every proposal row with its full payload;
- time to build the lead report (15 videos, 1,500 human labels) vs ``labeltool status``.
"""

from __future__ import annotations

import random
import tempfile
from pathlib import Path

import numpy as np

from bench.common import Row, median, time_calls

SURGEONS = {"B": ("N", 5), "C": ("I", 5), "D": ("E", 5), "E": ("E", 5), "F": ("I", 5), "G": ("N", 5),
            "H": ("N", 4), "I": ("N", 5)}
FRAMES = 300
SEEDS = 200


def _build(path: Path):  # (Store, specs)
    from sqlalchemy import insert

    from labeltool.images import bgr_to_jpeg
    from labeltool.masks import mask_to_rle
    from labeltool.store import Store
    from labeltool.store.models import Label, Proposal, Run
    from labeltool.store.videos import NewFrame, NewVideo, insert_video

    rng = np.random.default_rng(0)
    store = Store.open(f"sqlite:///{path}")
    jpeg = bgr_to_jpeg(np.full((16, 16, 3), 90, np.uint8))
    mask = np.zeros((16, 16), bool)
    mask[4:10, 2:8] = True
    rle = mask_to_rle(mask)

    def work(s):
        run = Run(proposer="classical", code_version="bench", status="finished")
        s.add(run)
        s.flush()
        rows, labels = [], []
        for surgeon, (skill, trials) in SURGEONS.items():
            for t in range(1, trials + 1):
                name = f"Suturing_{surgeon}{t:03d}"
                video = insert_video(s, NewVideo(
                    name=name, source_path=name, content_hash=name.ljust(64, "0"), native_fps=30, stored_fps=15,
                    native_size_wh=(16, 16), size_wh=(16, 16), native_frame_count=2 * FRAMES,
                    frames=[NewFrame(i, 2 * i, 2 * i / 30, jpeg) for i in range(FRAMES)],
                    trial=f"{surgeon}{t:03d}", surgeon=surgeon, skill_level=skill,
                ))
                d = float(rng.beta(2, 2))
                for frame in video.frames:
                    for tool in ("left", "right"):
                        score = float(np.clip(1 - d + rng.normal(0, 0.1), 0, 1))
                        flags = {"iou_prev": float(np.clip(1 - 0.5 * d + rng.normal(0, 0.05), 0, 1)),
                                 "tip_jump_px": float(abs(rng.normal(20 * d, 5))),
                                 "tool_missing": bool(rng.random() < d / 3)}
                        payload = {"tool": tool, "rle": rle, "tip_xy": [6.0, 9.0], "visible": True, "score": score,
                                   "status": "proposed", "source": "classical", "run_id": run.id, "author": None,
                                   "flags": flags}
                        rows.append({"run_id": run.id, "frame_id": frame.id, "tool": tool, "payload": payload,
                                     "area": 36, "score": score})
                        labels.append({"frame_id": frame.id, "tool": tool, "lane": 0, "rle_counts": rle["counts"],
                                       "height": 16, "width": 16, "bbox_x0": 2.0, "bbox_y0": 4.0, "bbox_x1": 8.0,
                                       "bbox_y1": 10.0, "area": 36, "tip_x": 6.0, "tip_y": 9.0, "visible": True,
                                       "score": score, "status": "proposed", "source": "classical",
                                       "run_id": run.id, "flags": flags, "version": 1})
        s.execute(insert(Proposal), rows)
        s.execute(insert(Label), labels)

    store.write(work)
    return store


def _coverage(plan, seed: int) -> tuple[int, int, int]:
    from labeltool.sample.allocate import Candidate, pick_videos, split_videos
    from labeltool.sample.service import _spread_key
    from labeltool.sample.strata import choose_levels, stratum_key

    pool = [d for d in plan.decisions if d.excluded is None]
    picks = pick_videos([Candidate(d.name, d.stratum, _spread_key(d, plan.levels)) for d in pool], 15, seed=seed)
    chosen = [d for d in pool if d.name in set(picks.picked)]
    lv = choose_levels([(d.skill, d.surgeon, d.bin) for d in chosen], 5)
    split = split_videos([Candidate(d.name, stratum_key(skill=d.skill, surgeon=d.surgeon, bin=d.bin, levels=lv),
                                    _spread_key(d, lv)) for d in chosen], 5, seed=seed)
    return _figures(chosen, {n for n, s in split.items() if s == "val"})


def _figures(chosen, val_names) -> tuple[int, int, int]:
    strata = len({(d.skill, d.bin) for d in chosen})
    surgeons = len({d.surgeon for d in chosen})
    val_skills = len({d.skill for d in chosen if d.name in val_names})
    return strata, surgeons, val_skills


def run() -> list[Row]:
    from sqlalchemy import select

    from labeltool.sample import SampleOptions, run_sample
    from labeltool.store.models import Proposal
    from labeltool.store.videos import status_summary

    rows: list[Row] = []
    with tempfile.TemporaryDirectory() as tmp:
        store = _build(Path(tmp) / "bench.db")
        opts = SampleOptions(n=15, n_val=5, seed=0, frames_per_video=100)
        plan = run_sample(store, opts, dry_run=True)
        ours = np.array([_coverage(plan, seed) for seed in range(SEEDS)])
        pool = [d for d in plan.decisions if d.excluded is None]
        base = []
        for seed in range(SEEDS):
            rng = random.Random(seed)
            chosen = rng.sample(pool, 15)
            base.append(_figures(chosen, {d.name for d in rng.sample(chosen, 5)}))
        base = np.array(base)
        for i, (name, of) in enumerate([("strata covered by 15 videos", 9), ("surgeons covered by 15 videos", 8),
                                        ("skill levels in the 5 val videos", 3)]):
            rows.append(Row("sample", f"{name} (of {of}, mean of {SEEDS} seeds)", float(ours[:, i].mean()), "count",
                            float(base[:, i].mean()), "simple random",
                            note=f"min {ours[:, i].min()} vs {base[:, i].min()}"))

        t_plan = median(time_calls(lambda: run_sample(store, opts, dry_run=True), repeat=5))
        t_read = median(time_calls(lambda: store.read(lambda s: len(list(s.scalars(select(Proposal))))), repeat=5))
        rows.append(Row("sample", "plan a sample, 39 videos x 600 proposals", 1000 * t_plan, "ms",
                        1000 * t_read, "read all proposals (full payload)"))

        from labeltool.review import build_report
        from labeltool.sample import assign_videos
        from labeltool.store.users import add_user
        run_sample(store, opts)
        store.write(lambda s: [add_user(s, n, "resident", "password1") for n in ("ana", "ben", "cho")])
        store.write(lambda s: assign_videos(s, ["ana", "ben", "cho"]))
        _edit_selected(store)
        t_report = median(time_calls(lambda: build_report(store), repeat=3))
        t_status = median(time_calls(lambda: store.read(status_summary), repeat=3))
        rows.append(Row("review", "lead report, 15 videos, 1,500 human labels", 1000 * t_report, "ms",
                        1000 * t_status, "labeltool status"))
        store.close()
    return rows


def _edit_selected(store) -> None:
    """Residents correct the left tool of every selected frame (1,500 labels)."""
    from sqlalchemy import select

    from labeltool.record import LabelStatus
    from labeltool.store.labels import get_label, save_label
    from labeltool.store.models import Assignment, Frame, FrameSelection

    def work(s):
        owner = {a.video_id: a.user_id for a in s.scalars(select(Assignment))}
        frames = s.execute(select(Frame.id, Frame.video_id).join(FrameSelection, FrameSelection.frame_id == Frame.id)).all()
        for frame_id, video_id in frames:
            rec = get_label(s, frame_id, "left")
            if rec is None:
                continue
            mask = rec.mask.copy()
            mask[10, 2:8] = True
            save_label(s, rec.with_changes(mask=mask, status=LabelStatus.CORRECTED, source="human", score=None),
                       frame_id=frame_id, expected_version=rec.version, user_id=owner[video_id])

    store.write(work)
