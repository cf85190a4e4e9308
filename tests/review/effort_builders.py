"""A scripted store whose effort figures are computed by hand in the tests.

Two videos of 16x16 frames. Every proposal: left mask rows 4:10 x cols 1:6 (30 px), tip
(5, 9); right rows 4:10 x cols 9:14 (30 px), tip (13, 9). Suturing_B001 frames 0-2 come
from run 1 (``classical``); Suturing_D001 frames 0-1 from run 2 (``learned``, model 1
``learned-1``); D001 frame 2 has no proposal (drawn from scratch). ana holds B001, ben
D001. Every action goes through the curation functions the UI calls, then its revisions get
the clock time below (UTC, 2025-03-04):

========  =====  =====  ======================================  =======================
time      who    frame  action                                  seconds credited
========  =====  =====  ======================================  =======================
10:00:00  ana    B0     accept frame (both tools)               0, 0 (first of sitting)
10:00:30  ana    B1     right mask -> cols 9:12 (18 px)         30
10:01:00  ana    B1     right tip -> (10, 9)                    30
10:01:20  ana    B1     accept right                            20
10:01:30  ana    B1     accept left                             10
10:20:00  ana    B2     left absent                             0 (gap > 5 min)
10:20:40  ana    B2     accept right                            40
10:10:00  ben    D0     left mask -> cols 1:8 (42 px)           0 (first of sitting)
10:10:50  ben    D0     accept left                             50
10:11:00  ben    D0     accept right                            10
10:12:00  ben    D1     right mask -> cols 9:13 (not accepted)  60
10:14:00  ben    D2     left drawn: cols 1:6                    120
10:14:30  ben    D2     right absent                            30
10:15:00  ben    D2     accept left                             30
========  =====  =====  ======================================  =======================
"""

from __future__ import annotations

from datetime import datetime

import numpy as np
from sqlalchemy import func, select, update

from labeltool.curate.actions import mark_absent, save_mask, set_frame_status, set_status, set_tip
from labeltool.curate.frames import load_view
from labeltool.curate.users import SessionUser
from labeltool.images import bgr_to_jpeg
from labeltool.record import LabelRecord
from labeltool.store import Store
from labeltool.store.assignments import activate
from labeltool.store.labels import apply_proposal
from labeltool.store.models import Revision, Run
from labeltool.store.models_registry import register_model
from labeltool.store.users import add_user
from labeltool.store.videos import insert_video
from tests.sample.builders import H, VideoSpec, W, new_video, tool_mask

PASSWORDS = {"ana": "ana-password", "ben": "ben-password", "lea": "lea-password"}
DAY = datetime(2025, 3, 4)
VALIDATION = {"seen": {"frames": 4, "iou_median": 0.91, "tip_px_median": 2.5},
              "unseen": {"frames": 2, "iou_median": 0.8, "tip_px_median": 4.0}}


def at(hh: int, mm: int, ss: int = 0) -> datetime:
    return DAY.replace(hour=hh, minute=mm, second=ss)


def proposal(tool: str, **flags) -> LabelRecord:
    x0 = 1 if tool == "left" else 9
    return LabelRecord.from_mask(tool_mask(x0, x0 + 5), tool=tool, tip_xy=(x0 + 4.0, 9.0), score=0.8,
                                 source="fixture", flags=flags)


class Script:
    """Runs curation actions as a user and stamps their revisions with a clock time."""

    def __init__(self, store: Store, users: dict[str, SessionUser], videos: dict[str, int]) -> None:
        self.store, self.users, self.videos = store, users, videos

    def _version(self, who: str, video: str, frame: int, tool: str) -> int:
        view = load_view(self.store, self.users[who], self.videos[video], frame)
        return view.labels[tool].version

    def do(self, when: datetime, who: str, video: str, frame: int, verb: str, tool: str | None = None, arg=None):
        last = self.store.read(lambda s: s.scalar(select(func.max(Revision.id)))) or 0
        user, vid = self.users[who], self.videos[video]
        if verb == "accept-frame":
            view = load_view(self.store, user, vid, frame)
            set_frame_status(self.store, user, vid, frame, {t: r.version for t, r in view.labels.items()}, "accepted")
        else:
            version = self._version(who, video, frame, tool)
            if verb == "mask":
                save_mask(self.store, user, vid, frame, tool, version, arg)
            elif verb == "tip":
                set_tip(self.store, user, vid, frame, tool, version, arg)
            elif verb == "absent":
                mark_absent(self.store, user, vid, frame, tool, version)
            elif verb == "accept":
                set_status(self.store, user, vid, frame, tool, version, "accepted")
            else:
                raise ValueError(verb)
        self.store.write(lambda s: s.execute(update(Revision).where(Revision.id > last).values(created_at=when)))


def build_effort_store(store: Store) -> None:
    jpeg = bgr_to_jpeg(np.full((H, W, 3), 90, np.uint8))
    ids: dict = {}

    def setup(s):
        model = register_model(s, kind="learned", weights=b"weights", size_wh=(W, H), code_version="test",
                               train_labels={"count": 12, "frames": 6, "videos": ["Suturing_B001"]},
                               params={}, train_seconds=1.5, validation=VALIDATION)
        classical = Run(proposer="classical", code_version="test", status="finished")
        learned = Run(proposer="learned", model_ids={"model_id": model.id}, code_version="test", status="finished")
        s.add_all([classical, learned])
        s.flush()
        for name, surgeon, run, flags, proposed in (("Suturing_B001", "B", classical, {}, 3),
                                                    ("Suturing_D001", "D", learned, {"model_id": model.id}, 2)):
            video = insert_video(s, new_video(VideoSpec(name, surgeon, 0.0, frames=3), jpeg))
            ids[name] = video.id
            for frame in video.frames[:proposed]:
                for tool in ("left", "right"):
                    apply_proposal(s, proposal(tool, **flags), frame_id=frame.id, run_id=run.id)
        users = {}
        for name, role in (("ana", "resident"), ("ben", "resident"), ("lea", "lead")):
            u = add_user(s, name, role, PASSWORDS[name])
            users[name] = SessionUser(u.id, u.name, u.role)
        activate(s, video_id=ids["Suturing_B001"], user_id=users["ana"].id, lane=0)
        activate(s, video_id=ids["Suturing_D001"], user_id=users["ben"].id, lane=0)
        ids["users"] = users

    store.write(setup)
    run = Script(store, ids.pop("users"), ids)
    B, D = "Suturing_B001", "Suturing_D001"
    run.do(at(10, 0), "ana", B, 0, "accept-frame")
    run.do(at(10, 0, 30), "ana", B, 1, "mask", "right", tool_mask(9, 12))
    run.do(at(10, 1), "ana", B, 1, "tip", "right", (10.0, 9.0))
    run.do(at(10, 1, 20), "ana", B, 1, "accept", "right")
    run.do(at(10, 1, 30), "ana", B, 1, "accept", "left")
    run.do(at(10, 20), "ana", B, 2, "absent", "left")
    run.do(at(10, 20, 40), "ana", B, 2, "accept", "right")
    run.do(at(10, 10), "ben", D, 0, "mask", "left", tool_mask(1, 8))
    run.do(at(10, 10, 50), "ben", D, 0, "accept", "left")
    run.do(at(10, 11), "ben", D, 0, "accept", "right")
    run.do(at(10, 12), "ben", D, 1, "mask", "right", tool_mask(9, 13))
    run.do(at(10, 14), "ben", D, 2, "mask", "left", tool_mask(1, 6))
    run.do(at(10, 14, 30), "ben", D, 2, "absent", "right")
    run.do(at(10, 15), "ben", D, 2, "accept", "left")
