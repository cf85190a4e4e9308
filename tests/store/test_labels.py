"""Proposals, human edits, conflicts and history on a real SQLite file."""

import numpy as np
import pytest
from sqlalchemy import func, select

from labeltool.images import bgr_to_jpeg
from labeltool.record import LabelRecord, LabelStatus
from labeltool.store import StoreError
from labeltool.store.labels import (
    EditConflict,
    apply_proposal,
    get_label,
    labels_for_frames,
    proposals_for,
    revisions_for,
    save_label,
)
from labeltool.store.models import Proposal, Revision, Run
from labeltool.store.users import add_user
from labeltool.store.videos import NewFrame, NewVideo, frame_rgb, insert_video

H, W = 48, 64


@pytest.fixture
def frame_store(any_store):
    store = any_store
    jpeg = bgr_to_jpeg(np.full((H, W, 3), 128, np.uint8))
    new = NewVideo(
        name="Suturing_B001", source_path="/x.avi", content_hash="h" * 64, native_fps=30, stored_fps=15,
        native_size_wh=(W, H), size_wh=(W, H), native_frame_count=4,
        frames=[NewFrame(index=i, source_index=2 * i, timestamp_s=2 * i / 30, jpeg=jpeg) for i in range(2)],
    )

    def setup(s):
        video = insert_video(s, new)
        run = Run(proposer="classical", code_version="test")
        s.add(run)
        s.flush()
        add_user(s, "ana", "resident", "password1")
        add_user(s, "ben", "resident", "password2")
        return video.frames[0].id, run.id

    frame_id, run_id = store.write(setup)
    return store, frame_id, run_id


def _mask(x0, x1):
    m = np.zeros((H, W), bool)
    m[10:20, x0:x1] = True
    return m


def _user_id(store, name):
    from labeltool.store.users import get_user
    return store.read(lambda s: get_user(s, name).id)


def test_proposal_creates_label_and_history(frame_store):
    store, frame_id, run_id = frame_store
    rec = LabelRecord.from_mask(_mask(5, 15), tool="left", tip_xy=(6, 12), score=0.9, source="classical")
    assert store.write(lambda s, rec=rec: apply_proposal(s, rec, frame_id=frame_id, run_id=run_id)) == "new"
    assert store.write(lambda s, rec=rec: apply_proposal(s, rec, frame_id=frame_id, run_id=run_id)) == "duplicate"
    got = store.read(lambda s: get_label(s, frame_id, "left"))
    assert got.status is LabelStatus.PROPOSED and got.version == 1 and got.run_id == run_id
    assert got.area == 100 and got.video_id is not None and got.frame_index == 0
    assert store.read(lambda s: s.scalar(select(func.count()).select_from(Proposal))) == 1
    revs = store.read(lambda s: revisions_for(s, got.label_id))
    assert [r.action for r in revs] == ["propose"] and revs[0].before is None


def test_human_edit_is_never_replaced_by_a_proposal(frame_store):
    store, frame_id, run_id = frame_store
    prop = LabelRecord.from_mask(_mask(5, 15), tool="left", tip_xy=(6, 12), score=0.9, source="classical")
    store.write(lambda s: apply_proposal(s, prop, frame_id=frame_id, run_id=run_id))
    ana = _user_id(store, "ana")
    fixed = prop.with_changes(mask=_mask(5, 25), status=LabelStatus.CORRECTED, source="human", score=None)
    saved = store.write(lambda s: save_label(s, fixed, frame_id=frame_id, expected_version=1, user_id=ana))
    assert saved.version == 2 and saved.author == "ana" and saved.area == 200

    run2 = store.write(lambda s: (s.add(r := Run(proposer="classical", code_version="t")), s.flush(), r.id)[2])
    again = prop.with_changes(mask=_mask(0, 5))
    assert store.write(lambda s: apply_proposal(s, again, frame_id=frame_id, run_id=run2)) == "kept-human"
    now = store.read(lambda s: get_label(s, frame_id, "left"))
    assert now.area == 200 and now.status is LabelStatus.CORRECTED
    assert len(store.read(lambda s: proposals_for(s, frame_id, "left"))) == 2  # kept as a proposal only


def test_second_editor_gets_a_conflict_and_nothing_is_overwritten(frame_store):
    store, frame_id, run_id = frame_store
    prop = LabelRecord.from_mask(_mask(5, 15), tool="right", tip_xy=(6, 12), score=0.9, source="classical")
    store.write(lambda s: apply_proposal(s, prop, frame_id=frame_id, run_id=run_id))
    ana, ben = _user_id(store, "ana"), _user_id(store, "ben")
    a = prop.with_changes(mask=_mask(5, 30), status=LabelStatus.CORRECTED, source="human")
    b = prop.with_changes(mask=_mask(0, 8), status=LabelStatus.CORRECTED, source="human")
    store.write(lambda s: save_label(s, a, frame_id=frame_id, expected_version=1, user_id=ana))
    with pytest.raises(EditConflict) as info:
        store.write(lambda s: save_label(s, b, frame_id=frame_id, expected_version=1, user_id=ben))
    assert "changed by ana" in str(info.value) and info.value.current.area == 250
    now = store.read(lambda s: get_label(s, frame_id, "right"))
    assert now.area == 250 and now.version == 2
    n_revs = store.read(lambda s: s.scalar(select(func.count()).select_from(Revision)))
    assert n_revs == 2  # the refused save left no trace


def test_wrong_size_mask_is_refused(frame_store):
    store, frame_id, _ = frame_store
    rec = LabelRecord.from_mask(np.zeros((10, 10), bool), tool="left")
    with pytest.raises(StoreError, match="resize the mask"):
        store.write(lambda s: save_label(s, rec, frame_id=frame_id, expected_version=0, user_id=None))


def test_labels_for_frames_and_frame_pixels(frame_store):
    store, frame_id, run_id = frame_store
    for tool in ("left", "right"):
        rec = LabelRecord.from_mask(_mask(5, 15), tool=tool, score=0.5, source="classical")
        store.write(lambda s, rec=rec: apply_proposal(s, rec, frame_id=frame_id, run_id=run_id))
    got = store.read(lambda s: labels_for_frames(s, [frame_id]))
    assert set(got) == {(frame_id, "left"), (frame_id, "right")}
    rgb = store.read(lambda s: frame_rgb(s, frame_id))
    assert rgb.shape == (H, W, 3) and abs(int(rgb.mean()) - 128) <= 2
