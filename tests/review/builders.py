"""A small seeded store whose dashboard figures are computed by hand in the tests.

Videos (4 frames of 16x16 each): Suturing_B001 (novice, proposer "classical", score 0.9),
Suturing_D001 (expert, proposer "florence-sam2", score 0.6), Suturing_C001 (not sampled).
Every proposal: left mask rows 4:10 x cols 1:6 (30 px) with tip (5, 9); right mask rows
4:10 x cols 9:14 (30 px) with tip (13, 9). Sampling picks B001 and D001 with every frame;
ana holds B001 and ben D001 in lane 0, the other way round in lane 1. Human edits, with
their clock times (UTC, 2025-03-04):

=====  =====  ======  ====  ==========================================  ======
video  frame  tool    lane  edit                                        time
=====  =====  ======  ====  ==========================================  ======
B001   0      left    0     ana accepts as proposed                     10:05
B001   0      right   0     ana corrects: cols 9:12 (18 px), tip (10,9)  10:20
B001   1      left    0     ana marks absent                            10:40
B001   1      right   0     ana rejects                                 11:10
D001   0      left    0     ben corrects: cols 1:8 (42 px), tip (8, 13)  10:30
D001   0      left    0     ben accepts his correction                  10:31
B001   0      right   1     ben: cols 9:13 (24 px), tip (11, 9)          12:00
B001   0      left    1     ben: as proposed                            12:15
=====  =====  ======  ====  ==========================================  ======
"""

from __future__ import annotations

from datetime import datetime

import numpy as np
from sqlalchemy import select, update

from labeltool.images import bgr_to_jpeg
from labeltool.record import LabelRecord, LabelStatus
from labeltool.sample import SampleOptions, assign_videos, run_sample
from labeltool.store import Store
from labeltool.store.labels import apply_proposal, get_label, save_label
from labeltool.store.models import Frame, Revision, Run, Video
from labeltool.store.users import add_user, get_user
from labeltool.store.videos import insert_video
from tests.sample.builders import H, VideoSpec, W, new_video, tool_mask

PASSWORDS = {"ana": "ana-password", "ben": "ben-password", "lea": "lea-password"}
DAY = datetime(2025, 3, 4)


def at(hh: int, mm: int) -> datetime:
    return DAY.replace(hour=hh, minute=mm)


def proposal(tool: str, score: float, source: str) -> LabelRecord:
    x0 = 1 if tool == "left" else 9
    return LabelRecord.from_mask(tool_mask(x0, x0 + 5), tool=tool, tip_xy=(x0 + 4.0, 9.0), score=score, source=source)


def _frame(s, video: str, index: int) -> int:
    return s.scalar(select(Frame.id).join(Video).where(Video.name == video, Frame.index == index))


def _save(s, video, index, tool, *, user, lane=0, action, status, mask=None, tip=None, when):
    frame_id = _frame(s, video, index)
    current = get_label(s, frame_id, tool, lane)
    base = current if current is not None else proposal(tool, 0.5, "human")
    rec = base.with_changes(status=status, source="human", score=None, run_id=None, flags={})
    if mask is not None:
        rec = rec.with_changes(mask=mask)
    if tip is not None or status is LabelStatus.ABSENT:
        rec = rec.with_changes(tip_xy=tip)
    if status is LabelStatus.ABSENT:
        rec = rec.with_changes(mask=np.zeros((H, W), bool), visible=False)
    uid = get_user(s, user).id
    saved = save_label(s, rec, frame_id=frame_id, expected_version=current.version if current else 0,
                       user_id=uid, action=action, lane=lane)
    rev = s.scalar(select(Revision.id).where(Revision.label_id == saved.label_id).order_by(Revision.version.desc()))
    s.execute(update(Revision).where(Revision.id == rev).values(created_at=when))


def build_review_store(store: Store) -> None:
    jpeg = bgr_to_jpeg(np.full((H, W, 3), 90, np.uint8))
    specs = [("Suturing_B001", "B", "classical", 0.9), ("Suturing_D001", "D", "florence-sam2", 0.6),
             ("Suturing_C001", "C", "classical", 0.9)]

    def setup(s):
        runs = {}
        for name in ("classical", "florence-sam2"):
            runs[name] = Run(proposer=name, code_version="test", status="finished")
            s.add(runs[name])
        s.flush()
        for video_name, surgeon, proposer, score in specs:
            video = insert_video(s, new_video(VideoSpec(video_name, surgeon, 0.0, frames=4), jpeg))
            for frame in video.frames:
                for tool in ("left", "right"):
                    apply_proposal(s, proposal(tool, score, proposer), frame_id=frame.id, run_id=runs[proposer].id)
        add_user(s, "ana", "resident", PASSWORDS["ana"])
        add_user(s, "ben", "resident", PASSWORDS["ben"])
        add_user(s, "lea", "lead", PASSWORDS["lea"])

    store.write(setup)
    run_sample(store, SampleOptions(n=2, n_val=1, seed=0, exclude=("Suturing_C001",), frames_per_video=None, batch="b1"))
    store.write(lambda s: assign_videos(s, ["ana", "ben"], lane=0))
    store.write(lambda s: assign_videos(s, ["ana", "ben"], lane=1))
    S = LabelStatus

    def edits(s):
        _save(s, "Suturing_B001", 0, "left", user="ana", action="accept", status=S.ACCEPTED, when=at(10, 5))
        _save(s, "Suturing_B001", 0, "right", user="ana", action="edit", status=S.CORRECTED,
              mask=tool_mask(9, 12), tip=(10.0, 9.0), when=at(10, 20))
        _save(s, "Suturing_B001", 1, "left", user="ana", action="absent", status=S.ABSENT, when=at(10, 40))
        _save(s, "Suturing_B001", 1, "right", user="ana", action="reject", status=S.REJECTED, when=at(11, 10))
        _save(s, "Suturing_D001", 0, "left", user="ben", action="edit", status=S.CORRECTED,
              mask=tool_mask(1, 8), tip=(8.0, 13.0), when=at(10, 30))
        _save(s, "Suturing_D001", 0, "left", user="ben", action="accept", status=S.ACCEPTED, when=at(10, 31))
        _save(s, "Suturing_B001", 0, "right", user="ben", lane=1, action="edit", status=S.CORRECTED,
              mask=tool_mask(9, 13), tip=(11.0, 9.0), when=at(12, 0))
        _save(s, "Suturing_B001", 0, "left", user="ben", lane=1, action="accept", status=S.ACCEPTED,
              mask=tool_mask(1, 6), tip=(5.0, 9.0), when=at(12, 15))

    store.write(edits)
