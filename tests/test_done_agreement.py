"""One meaning of "done": the queue, `progress --json`, the dashboard and the export agree.

A store with every status (lane 0) on one video of 10 frames, assigned to a resident; a
label in lane 1 that no lane-0 count may see. The expectation is computed from the
vocabulary (``LabelStatus.DONE``, ``frame_done``) and checked against the hand count.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from labeltool.images import bgr_to_jpeg
from labeltool.record import TOOLS, LabelRecord, LabelStatus, frame_done
from labeltool.store import Store
from labeltool.store.labels import apply_proposal, save_label
from labeltool.store.models import Assignment, Run
from labeltool.store.users import add_user
from labeltool.store.videos import insert_video
from tests.sample.builders import H, VideoSpec, W, new_video, tool_mask

P, C, A, R, X = (LabelStatus.PROPOSED, LabelStatus.CORRECTED, LabelStatus.ACCEPTED, LabelStatus.REJECTED,
                 LabelStatus.ABSENT)
VIDEO = "Suturing_B001"
PASSWORD = "agree-password"
# frame index -> (left, right) lane-0 status; None: no label at all
STATUSES: dict[int, tuple[LabelStatus | None, LabelStatus | None]] = {
    0: (A, A),        # done, two instances
    1: (A, X),        # done, one instance and a known negative
    2: (X, X),        # done, a background image
    3: (A, R),        # done, but the rejected tool keeps it out of an export
    4: (R, R),        # done, nothing usable
    5: (C, A),        # a correction nobody accepted yet: still to do
    6: (C, C),        # still to do
    7: (P, A),        # still to do
    8: (P, P),        # still to do
    9: (None, None),  # nothing stored
}


def _record(tool: str, status: LabelStatus) -> LabelRecord:
    if status is LabelStatus.ABSENT:
        return LabelRecord.absent(tool=tool, size_hw=(H, W), status=status, source="human")
    x0 = 1 if tool == "left" else 9
    score, source = (0.7, "classical") if status is LabelStatus.PROPOSED else (None, "human")
    return LabelRecord.from_mask(tool_mask(x0, x0 + 5), tool=tool, tip_xy=(x0 + 4.0, 9.0), score=score,
                                 source=source, status=status)


@pytest.fixture
def every_status(db_url: str):
    store = Store.open(db_url)
    jpeg = bgr_to_jpeg(np.full((H, W, 3), 90, np.uint8))

    def build(s) -> None:
        video = insert_video(s, new_video(VideoSpec(VIDEO, "B", 0.0, frames=len(STATUSES)), jpeg))
        video.split = "train"
        rita = add_user(s, "rita", "resident", PASSWORD)
        remy = add_user(s, "remy", "resident", PASSWORD)
        add_user(s, "leo", "lead", PASSWORD)
        s.add_all([Assignment(video_id=video.id, user_id=rita.id, lane=0),
                   Assignment(video_id=video.id, user_id=remy.id, lane=1)])
        run = Run(proposer="classical", code_version="test", status="finished")
        s.add(run)
        s.flush()
        for frame in video.frames:
            for tool, status in zip(TOOLS, STATUSES[frame.index]):
                if status is None:
                    continue
                apply_proposal(s, _record(tool, LabelStatus.PROPOSED), frame_id=frame.id, run_id=run.id)
                if status is not LabelStatus.PROPOSED:
                    save_label(s, _record(tool, status), frame_id=frame.id, expected_version=1, user_id=rita.id,
                               action=status.value)
        eight = next(f for f in video.frames if f.index == 8)  # a second annotator's label: lane 1 only
        save_label(s, _record("left", A), frame_id=eight.id, expected_version=0, user_id=remy.id, action="accept",
                   lane=1)

    store.write(build)
    yield store
    store.close()


def test_queue_progress_dashboard_and_export_agree_on_done(every_status: Store, db_url: str, tmp_path):
    import gradio as gr
    from starlette.requests import Request

    from labeltool.curate.login import login
    from labeltool.curate.queue import frame_items, visible_videos
    from labeltool.curate.users import SessionUser
    from labeltool.export import ExportOptions, export_dataset
    from labeltool.review.progress import STATUS_COLUMNS
    from labeltool.ui.auth import SESSION_COOKIE
    from labeltool.ui.dashboard import SHOWN, dashboard_outputs
    from labeltool.ui.views import queue_rows

    store = every_status
    done_frames = {i for i, st in STATUSES.items() if frame_done(dict(zip(TOOLS, st)))}
    done_labels = sum(1 for st in STATUSES.values() for s in st if s is not None and s.is_done)
    exported_frames = {i for i in done_frames if LabelStatus.REJECTED not in STATUSES[i]}
    exported_labels = sum(2 for _ in exported_frames)
    n_labels = len(TOOLS) * len(STATUSES)
    assert (done_frames, done_labels, exported_frames) == ({0, 1, 2, 3, 4}, 12, {0, 1, 2})  # the hand count
    corrected = sum(st.count(C) for st in STATUSES.values())

    # the queue: done frames leave it, the video picker counts them
    _, token_user = login(store, "rita", PASSWORD)
    rita = SessionUser(id=token_user.id, name="rita", role="resident")
    (item,) = store.read(lambda s: visible_videos(s, rita))
    items = store.read(lambda s: frame_items(s, item.video_id, item.lane))
    assert item.done == len(done_frames) and {it.index for it in items if it.done} == done_frames
    assert {row[0] for row in queue_rows(items)} == set(STATUSES) - done_frames

    # `labeltool progress --json`: done labels and done frames; corrections are still to do
    from labeltool.cli import cli

    res = CliRunner().invoke(cli, ["--db", db_url, "progress", "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    totals, (row,) = report["totals"], report["videos"]
    assert row["video"] == VIDEO and row["labels"] == n_labels
    assert totals["frames_done"] == row["frames_done"] == len(done_frames)
    assert totals["to_do"] == n_labels - done_labels and totals["corrected"] == corrected
    assert totals["done_pct"] == round(100 * done_labels / n_labels, 2)
    assert {k: totals[k] for k in STATUS_COLUMNS} == {
        s.value: sum(st.count(s) for st in STATUSES.values()) for s in LabelStatus.HUMAN}
    (rita_row,) = [r for r in report["residents"] if r["resident"] == "rita"]
    assert rita_row["to_do"] == n_labels - done_labels

    # the dashboard shows the same report
    lead_token, _ = login(store, "leo", PASSWORD)
    scope = {"type": "http", "method": "POST", "path": "/", "query_string": b"",
             "headers": [(b"cookie", f"{SESSION_COOKIE}={lead_token}".encode())]}
    out = dashboard_outputs(store, gr.Request(request=Request(scope)))
    assert f"{len(done_frames)} / {len(STATUSES)} frames done" in out[0], out[0]
    assert f"{totals['done_pct']}% done" in out[0] and f"{totals['to_do']} to do" in out[0]
    videos = dict(zip(SHOWN, out[2:2 + len(SHOWN)]))["videos"].set_index("video")
    assert videos.loc[VIDEO, "frames_done"] == len(done_frames) and videos.loc[VIDEO, "to_do"] == totals["to_do"]

    # the default export: exactly the done frames without a rejected tool, and it says why the others are not there
    result = export_dataset(store, tmp_path / "coco", fmt="coco", options=ExportOptions(progress=False))
    counts = result.manifest["counts"]
    assert counts["images"] == len(exported_frames) and counts["per_split"]["train"]["background_images"] == 1
    half_done = {i for i, st in STATUSES.items() if i not in done_frames and set(st) & LabelStatus.EXPORTABLE}
    assert counts["skipped"] == {"frames with a rejected tool": len(done_frames - exported_frames),
                                 "frames with an undecided tool": len(half_done)}  # frames 3, 4 and 5, 7
    assert counts["images"] + counts["skipped"]["frames with a rejected tool"] == len(done_frames)
    assert result.manifest["store"]["labels_exported"] == exported_labels
    coco = json.loads((result.out / "annotations" / "instances_train.json").read_text())
    assert sorted(im["frame_index"] for im in coco["images"]) == sorted(exported_frames)
    assert {a["status"] for a in coco["annotations"]} == {"accepted"}  # absent tools are negatives, not instances
