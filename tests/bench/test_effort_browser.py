"""The scripted resident of ``bench effort`` on two frames, in the real browser (short).

Proposals are the ground truth, changed in known ways: frame A exactly right (the policy
accepts both tools, no edit); frame B's left tip 8 px off (one tip click, then accept) and
its right mask with a disc of missing pixels (brush strokes until IoU >= 0.95, then a tip
check and accept). Every change goes through the page; the store must then hold labels that
pass the policy's thresholds, and the resident's log the expected steps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.browser, pytest.mark.slow]

FRAME_A, FRAME_B = 3, 6


@pytest.fixture(scope="module")
def effort_scene(tmp_path_factory: pytest.TempPathFactory):
    from bench.bench_effort import PASSWORD, RESIDENT
    from labeltool.ingest import ingest_path
    from labeltool.record import LabelRecord
    from labeltool.store import Store
    from labeltool.store.assignments import activate
    from labeltool.store.labels import apply_proposal
    from labeltool.store.models import Run
    from labeltool.store.users import add_user
    from labeltool.store.videos import list_videos
    from labeltool.synth import generate_dataset, load_ground_truth
    from tests.export.builders import gt_record

    tmp = tmp_path_factory.mktemp("effort-browser")
    generate_dataset(tmp / "data", n_videos=1, seed=77, duration_s=1.0, scene="jigsaws", workers=1)
    db = tmp / "store.db"
    store = Store.open(f"sqlite:///{db}")
    assert ingest_path(store, tmp / "data").ok
    name, video_id, frames = store.read(lambda s: [(v.name, v.id, [(f.index, f.id, f.source_index) for f in v.frames])
                                                   for v in list_videos(s)][0])
    gt = load_ground_truth(tmp / "data", name)

    def write(s):
        uid = add_user(s, RESIDENT, "resident", PASSWORD).id
        activate(s, video_id=video_id, user_id=uid, lane=0)
        run = Run(proposer="truth-changed", code_version="test", status="finished")
        s.add(run)
        s.flush()
        for index, frame_id, src in frames:
            if index not in (FRAME_A, FRAME_B):
                continue
            for k in range(2):
                rec = gt_record(gt, src, k, source="truth-changed")
                rec = LabelRecord.from_payload({**rec.to_payload(), "status": "proposed"})
                if index == FRAME_B and k == 0 and rec.tip_xy is not None:
                    rec = rec.with_changes(tip_xy=(rec.tip_xy[0], max(rec.tip_xy[1] - 8.0, 0.0)))
                if index == FRAME_B and k == 1 and not rec.is_empty:
                    mask = rec.mask.copy()
                    ys, xs = np.nonzero(mask)
                    cy, cx = int(np.median(ys)), int(np.median(xs))
                    yy, xx = np.ogrid[:mask.shape[0], :mask.shape[1]]
                    mask[(yy - cy) ** 2 + (xx - cx) ** 2 <= 14 ** 2] = False
                    rec = rec.with_changes(mask=mask)
                apply_proposal(s, rec, frame_id=frame_id, run_id=run.id)

    store.write(write)
    yield {"db": db, "store": store, "video": name, "gt": {name: gt}, "frames": {i: (f, src) for i, f, src in frames},
           "data": tmp / "data"}
    store.close()


def test_the_policy_through_the_page_on_two_frames(effort_scene, tmp_path: Path):
    from playwright.sync_api import sync_playwright

    from bench.bench_effort import PASSWORD, RESIDENT, FrameEffort, Server
    from bench.effort_page import VIEWPORT, ResidentPage, launch
    from bench.effort_resident import Resident

    s = effort_scene
    server = Server(s["db"], tmp_path / "serve.log")
    try:
        server.wait()
        with sync_playwright() as pw:
            browser = launch(pw)
            try:
                page = ResidentPage(browser.new_context(viewport=VIEWPORT).new_page())
                page.login(server.url, RESIDENT, PASSWORD)
                page.open_video(s["video"])
                resident = Resident(page, s["store"], s["gt"])
                efforts = {}
                for index in (FRAME_A, FRAME_B):
                    frame_id, src = s["frames"][index]
                    efforts[index] = FrameEffort(s["video"], index)
                    resident.work_frame(s["video"], index, frame_id, src, efforts[index])
            finally:
                browser.close()
    finally:
        server.stop()
    a, b = efforts[FRAME_A], efforts[FRAME_B]
    assert (a.actions, a.unmodified) == (2, 2)
    steps = [(f, tool, kind) for _v, f, tool, kind in resident.log]
    assert steps[:2] == [(FRAME_A, "left", "accept"), (FRAME_A, "right", "accept")]
    left_b = [kind for f, tool, kind in steps if f == FRAME_B and tool == "left"]
    right_b = [kind for f, tool, kind in steps if f == FRAME_B and tool == "right"]
    assert left_b == ["tip", "accept"]
    assert right_b[0] == "brush" and right_b[-1] == "accept" and len(right_b) <= 6
    assert b.unmodified == 0
    for index in (FRAME_A, FRAME_B):
        frame_id, src = s["frames"][index]
        judged = resident.final(s["video"], frame_id, src)
        assert all(j.good for j in judged), (index, judged)
