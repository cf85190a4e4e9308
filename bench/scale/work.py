"""The residents' part of the scale store: corrections, decisions, lane 1, re-dating, depth cache.

Every change goes through :func:`labeltool.store.labels.save_label` with the record the
correction UI would save (``labeltool.curate.actions``): a correction is the true mask and tip,
status ``corrected``, source ``human``, the proposer kept in ``flags.proposal_source``;
accepting sets ``accepted``; a tool out of view is marked ``absent`` (empty mask, no tip);
rejecting keeps the proposal with status ``rejected``.
"""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import numpy as np

from bench.scale.builder import START, STRETCH, _Masks, pool_walk, trials
from bench.scale.pool import FramePool

REJECT_SHARE = 0.03
LEFT_CORRECTED_SHARE = 0.10  # of the stretch: corrected, not yet accepted
SECONDS_PER_CHANGE = 40      # a resident's pace: ~45 frames an hour with two or three changes each


def _human(cur: Any, **changes: Any) -> Any:
    from labeltool.record import HUMAN_SOURCE, LabelStatus

    flags = {k: v for k, v in cur.flags.items() if k != "tip_outside_mask"}
    if cur.source != HUMAN_SOURCE:
        flags.setdefault("proposal_source", cur.source)
    return cur.with_changes(source=HUMAN_SOURCE, score=None, flags=flags, **{"status": LabelStatus.CORRECTED, **changes})


def _label_frame(session, masks: _Masks, user_id: int, frame_id: int, p: int, current: dict, *, lane: int,
                 rng: np.random.Generator, accept: bool) -> int:
    """One frame's labels done by hand (both tools); returns the number of changes saved."""
    from labeltool.masks import empty_rle
    from labeltool.record import TOOLS, LabelStatus
    from labeltool.store.labels import save_label

    pool = masks.pool
    changes = 0
    for k, tool in enumerate(TOOLS):
        cur = current[tool]
        version = cur.version

        def save(record, action, version=version):
            return save_label(session, record, frame_id=frame_id, expected_version=version, user_id=user_id,
                              action=action, lane=lane)

        if not pool.masks[p, k].any():
            save(_human(cur, rle=empty_rle(cur.size_hw), tip_xy=None, visible=False, status=LabelStatus.ABSENT),
                 "absent")
            changes += 1
            continue
        if lane == 0 and rng.random() < REJECT_SHARE:
            save(cur.with_changes(status=LabelStatus.REJECTED), "reject")
            changes += 1
            continue
        tip = tuple(float(v) for v in pool.tip_xy[p, k]) if pool.visible[p, k] else None
        rle = masks.rle(p, k, 3 if lane == 0 else 0)  # a second annotator draws a little wider
        fixed = save(_human(cur, rle=rle, tip_xy=tip, visible=True), "edit")
        changes += 1
        if accept:
            save(fixed.with_changes(status=LabelStatus.ACCEPTED), "accept", version=fixed.version)
            changes += 1
    return changes


def do_the_work(store, pool: FramePool, masks: _Masks, spec: Any, owners: dict[int, tuple[str, str | None]],
                batch: str) -> dict[str, int]:
    """Lane 0: selected frames and a stretch per picked video; lane 1: the selected frames.

    Each label starts from what the editor shows (:func:`labeltool.curate.frames.current_records`:
    lane 1 from the newest proposal, version 0).
    """
    from sqlalchemy import select

    from labeltool.curate.frames import current_records
    from labeltool.store.models import Frame, FrameSelection, Video
    from labeltool.store.users import get_user

    order = {name: i for i, (name, _s, _k) in enumerate(trials(spec.n_videos))}
    counts = {"frames": 0, "changes": 0}
    for video_id, (first, second) in sorted(owners.items()):
        def work(session, video_id=video_id, first=first, second=second) -> None:
            video = session.get(Video, video_id)
            i = order[video.name]
            walk = pool_walk(pool, i, video.frame_count)
            frames = session.scalars(select(Frame).where(Frame.video_id == video_id).order_by(Frame.index)).all()
            selected = set(session.scalars(
                select(FrameSelection.frame_id).join(Frame, Frame.id == FrameSelection.frame_id)
                .where(FrameSelection.batch == batch, Frame.video_id == video_id)))
            rng = np.random.default_rng(4000 + i)
            length = max(1, int(STRETCH * len(frames)))
            start = int(rng.integers(0, len(frames) - length + 1))
            stretch = {f.id for f in frames[start:start + length]}
            lanes = [(0, first, selected | stretch)] + ([(1, second, selected)] if second else [])
            for lane, who, frame_ids in lanes:
                user_id = get_user(session, who).id
                for frame in frames:
                    if frame.id not in frame_ids:
                        continue
                    accept = frame.id in selected or rng.random() >= LEFT_CORRECTED_SHARE
                    counts["changes"] += _label_frame(
                        session, masks, user_id, frame.id, int(walk[frame.index]), current_records(session, frame, lane),
                        lane=lane, rng=rng, accept=accept)
                    counts["frames"] += 1

        store.write(work)
    return counts


def redate(store, residents: tuple[str, ...]) -> int:
    """Spread each resident's revisions over working hours (Mon-Fri 8-17) from :data:`START`."""
    from sqlalchemy import select, update

    from labeltool.store.models import Revision, User

    def when(k: int):
        minutes = k * SECONDS_PER_CHANGE / 60.0
        day, minute = divmod(minutes, 9 * 60)
        week, weekday = divmod(int(day), 5)
        return START + timedelta(days=7 * week + weekday, minutes=minute)

    def go(session) -> int:
        n = 0
        for offset, name in enumerate(residents):
            uid = session.scalar(select(User.id).where(User.name == name))
            ids = session.scalars(select(Revision.id).where(Revision.user_id == uid).order_by(Revision.id)).all()
            rows = [{"id": rid, "created_at": when(k) + timedelta(minutes=17 * offset)} for k, rid in enumerate(ids)]
            if rows:
                session.execute(update(Revision), rows)  # ORM bulk update by primary key
            n += len(rows)
        return n

    return store.write(go)


def cache_depth(store, pool: FramePool, model_dir: str, n_videos: int) -> int:
    """Depth maps of every frame a person labelled in lane 0, under the small model's cache key."""
    from pathlib import Path

    from sqlalchemy import select

    from labeltool.record import LabelStatus
    from labeltool.store.models import Frame, Label, Video
    from labeltool.track3d import service

    key = f"depth-anything:{Path(model_dir).resolve()}"
    rows = store.read(lambda s: s.execute(
        select(Frame.id, Frame.index, Video.name, Video.frame_count).join(Video, Video.id == Frame.video_id)
        .join(Label, Label.frame_id == Frame.id)
        .where(Label.lane == 0, Label.status.in_(LabelStatus.values(LabelStatus.HUMAN)))
        .distinct().order_by(Frame.id)).all())
    order = {name: i for i, (name, _s, _k) in enumerate(trials(n_videos))}
    h, w = pool.depth_f16.shape[1:]
    for start in range(0, len(rows), 256):
        items = [(int(fid), (h, w, pool.depth_f16[int(pool_walk(pool, order[name], n)[index])].tobytes()))
                 for fid, index, name, n in rows[start:start + 256]]
        store.write(lambda s, items=items: service.save_cached(s, key, items))
    return len(rows)
