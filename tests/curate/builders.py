"""The curation store every curate, UI and reliability test starts from, and ways to read it back.

:func:`populate` adds to an ingested synthetic store: users (two residents, an engineer, a
lead; one password), assignments (rita holds B001 and C001, remy D001 and lane 1 of B001),
a sampler pick of C001 with frame selections, and proposals made from the synthetic ground
truth (shifted and dilated masks, jittered tips; the right tool lost on two frames) through
``apply_proposal`` with a run of proposer ``test-fixture``, so no real proposer is needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from labeltool.record import TOOLS, LabelRecord
from labeltool.store import Store
from labeltool.store.labels import get_label
from labeltool.store.videos import get_frame, get_video

PASSWORD = "correct-horse-9"
USERS = {  # name -> role
    "rita": "resident",
    "remy": "resident",
    "eve": "engineer",
    "leo": "lead",
}
SHIFT_PX = 5
DILATE_PX = 3
MISSED = {("Suturing_B001", 9, "right"), ("Suturing_B001", 19, "right")}  # the proposer lost these tools


def bad_mask(mask: np.ndarray) -> np.ndarray:
    """A plausible but imperfect proposal: dilated and shifted right (no wrap-around)."""
    import cv2

    k = 2 * DILATE_PX + 1
    out = cv2.dilate(mask.astype(np.uint8), np.ones((k, k), np.uint8)).astype(bool)
    shifted = np.zeros_like(out)
    shifted[:, SHIFT_PX:] = out[:, :-SHIFT_PX]
    return shifted


def populate(store: Store, synth_dir: Path) -> dict:
    """Users, assignments, one sampled video, frame selections and proposals for every frame."""
    from sqlalchemy import select

    from labeltool.masks import mask_iou
    from labeltool.store.labels import apply_proposal
    from labeltool.store.models import Assignment, Frame, FrameSelection, Run, SamplingDecision, Video
    from labeltool.store.users import add_user
    from labeltool.synth import load_ground_truth

    rng = np.random.default_rng(5)
    info: dict = {"users": {}, "videos": {}}

    def _tx(session) -> None:
        for name, role in USERS.items():
            info["users"][name] = add_user(session, name, role, PASSWORD).id
        videos = list(session.scalars(select(Video).order_by(Video.name)))
        for v in videos:
            info["videos"][v.name] = v.id
        b, c, d = (v.id for v in videos[:3])
        session.add_all([
            Assignment(video_id=b, user_id=info["users"]["rita"], lane=0),
            Assignment(video_id=c, user_id=info["users"]["rita"], lane=0),
            Assignment(video_id=d, user_id=info["users"]["remy"], lane=0),
            Assignment(video_id=b, user_id=info["users"]["remy"], lane=1),  # second annotator
        ])
        session.add(SamplingDecision(batch="b1", video_id=c, picked=True, split="train", stratum="I", seed=0, reason={}))
        session.add(SamplingDecision(batch="b1", video_id=b, picked=False, split=None, stratum="N", seed=0, reason={}))
        run = Run(proposer="test-fixture", code_version="test", status="finished", params={})
        session.add(run)
        session.flush()
        for v in videos:
            gt = load_ground_truth(synth_dir, v.name)
            frames = list(session.scalars(select(Frame).where(Frame.video_id == v.id).order_by(Frame.index)))
            prev: dict[str, np.ndarray] = {}
            for fr in frames:
                for ti, tool in enumerate(TOOLS):
                    m = gt.mask(fr.source_index, ti)
                    if not m.any() or (v.name, fr.index, tool) in MISSED:
                        continue
                    bad = bad_mask(m)
                    tip = None
                    if gt.visible[fr.source_index, ti]:
                        tx, ty = gt.tip_xy[fr.source_index, ti] + rng.normal(0, 1.5, 2)
                        tip = (float(np.clip(tx, 0, v.width - 1)), float(np.clip(ty, 0, v.height - 1)))
                    flags = {"iou_prev": round(mask_iou(prev[tool], bad), 4)} if tool in prev else {}
                    rec = LabelRecord.from_mask(bad, tool=tool, tip_xy=tip, score=float(rng.uniform(0.5, 0.95)),
                                                source="test-fixture", flags=flags)
                    apply_proposal(session, rec, frame_id=fr.id, run_id=run.id)
                    prev[tool] = bad
            if v.id == c:
                for fr in frames[::7]:
                    session.add(FrameSelection(batch="b1", frame_id=fr.id, reason="spread", difficulty=None))
        info["run_id"] = run.id

    store.write(_tx)
    return info


def stored_label(store: Store, video_id: int, index: int, tool: str, lane: int = 0) -> LabelRecord | None:
    """The current label of one tool in frame ``index`` of a video (by id), as stored."""
    return store.read(lambda s: get_label(s, get_frame(s, video_id, index).id, tool, lane))


def label_at(store: Store, video: str, index: int, tool: str) -> LabelRecord | None:
    """The current lane-0 label of one tool in frame ``index`` of a video (by name)."""
    def _q(s):
        v = get_video(s, video)
        return get_label(s, get_frame(s, v.id, index).id, tool)

    return store.read(_q)
