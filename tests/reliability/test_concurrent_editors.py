"""8 editor processes saving to the same few labels: nothing lost, no 'database is locked'."""

from __future__ import annotations

import numpy as np
from sqlalchemy import func, select

from bench.loadtest import make_targets, run_editors
from labeltool.images import bgr_to_jpeg
from labeltool.record import LabelRecord
from labeltool.store import Store
from labeltool.store.labels import apply_proposal
from labeltool.store.models import Revision, Run
from labeltool.store.users import add_user
from labeltool.store.videos import NewFrame, NewVideo, insert_video

EDITORS = 8
SECONDS = 6.0


def seed_store(url: str) -> tuple[list[int], list[int]]:
    store = Store.open(url)
    jpeg = bgr_to_jpeg(np.zeros((120, 160, 3), np.uint8))
    new = NewVideo(
        name="Suturing_B001", source_path="/x.avi", content_hash="c" * 64, native_fps=30, stored_fps=15,
        native_size_wh=(160, 120), size_wh=(160, 120), native_frame_count=8,
        frames=[NewFrame(index=i, source_index=2 * i, timestamp_s=i / 15, jpeg=jpeg) for i in range(3)],
    )

    def setup(s):
        video = insert_video(s, new)
        run = Run(proposer="classical", code_version="test")
        s.add(run)
        s.flush()
        for f in video.frames:
            for tool in ("left", "right"):
                m = np.zeros((120, 160), bool)
                m[10:40, 10:60] = True
                apply_proposal(s, LabelRecord.from_mask(m, tool=tool, score=0.5, source="classical"),
                               frame_id=f.id, run_id=run.id)
        users = [add_user(s, f"editor{i}", "resident", "password123").id for i in range(EDITORS)]
        return [f.id for f in video.frames], users

    frames, users = store.write(setup)
    store.close()
    return frames, users


def test_eight_concurrent_editors_lose_nothing(any_db_url, tmp_path):
    frames, users = seed_store(any_db_url)
    counts = run_editors(any_db_url, users, make_targets(frames), SECONDS, tmp_path)
    print(f"\n{any_db_url.split(':')[0]}: {counts}")
    assert counts.errors == 0, counts
    assert counts.locked == 0, counts
    assert counts.lost == 0, counts
    assert counts.saved > 20 and counts.conflicts > 0, counts  # real contention happened
    assert counts.attempted == counts.saved + counts.conflicts
    store = Store.open(any_db_url)
    n_edits = store.read(lambda s: s.scalar(select(func.count()).select_from(Revision).where(Revision.action == "edit")))
    store.close()
    assert n_edits == counts.saved  # refused saves left no revision
