"""The sampler on real ingested synthetic videos, with proposals built from their ground truth.

Each proposal is the ground-truth mask and tip of its frame (the stored frame's native
``source_index``); its flags are computed like a proposer would: IoU with the previous stored
frame's mask, tip jump in pixels, tool missing when the tool has no pixel. Scores differ per
video. The test recomputes the difficulty from the ground truth on its own.
"""

import numpy as np
import pytest
from sqlalchemy import select

from labeltool.masks import mask_iou
from labeltool.record import TOOLS, LabelRecord
from labeltool.sample import SampleOptions, run_sample
from labeltool.store.labels import apply_proposal
from labeltool.store.models import Frame, FrameSelection, Run, SamplingDecision, Video
from labeltool.synth import load_ground_truth


def _signals(gt, source_indices, score):
    """Per stored frame and tool: (score, iou_prev, tip_jump_px, missing, mask, tip)."""
    out = []
    prev = {}
    for i, src in enumerate(source_indices):
        row = []
        for t in range(2):
            mask = gt.mask(src, t)
            present = bool(gt.present[src, t])
            tip = tuple(float(v) for v in gt.tip_xy[src, t]) if gt.visible[src, t] else None
            iou = jump = None
            if i > 0:
                iou = mask_iou(prev[t][0], mask)
                if tip is not None and prev[t][1] is not None:
                    jump = float(np.hypot(tip[0] - prev[t][1][0], tip[1] - prev[t][1][1]))
            row.append((score, iou, jump, not present, mask, tip))
            prev[t] = (mask, tip)
        out.append(row)
    return out


def _expected(signals):
    scores = [s[0] for row in signals for s in row]
    ious = [s[1] for row in signals for s in row if s[1] is not None]
    jumps = [s[2] for row in signals for s in row if s[2] is not None]
    missing = np.mean([any(s[3] for s in row) for row in signals])
    parts = [1 - np.mean(scores), 1 - np.mean(ious), min(1.0, np.mean(jumps) / 20.0) if jumps else None, missing]
    return float(np.mean([p for p in parts if p is not None]))


def test_sample_ingested_synthetic_videos(ingested_store, synth_dir):
    store = ingested_store
    videos = store.read(lambda s: [(v.id, v.name, v.width, v.height) for v in s.scalars(select(Video).order_by(Video.name))])
    assert len(videos) == 3
    expected = {}

    def propose(s):
        run = Run(proposer="gt-replay", code_version="test", status="finished")
        s.add(run)
        s.flush()
        for k, (vid, name, w, h) in enumerate(videos):
            gt = load_ground_truth(synth_dir, name)
            frames = list(s.scalars(select(Frame).where(Frame.video_id == vid).order_by(Frame.index)))
            assert gt.size_wh == (w, h)
            sig = _signals(gt, [f.source_index for f in frames], score=0.9 - 0.25 * k)
            expected[name] = (_expected(sig), sig)
            for frame, row in zip(frames, sig):
                for tool, (score, iou, jump, missing, mask, tip) in zip(TOOLS, row):
                    flags = {"iou_prev": iou, "tip_jump_px": jump, "tool_missing": missing}
                    rec = LabelRecord.from_mask(mask, tool=tool, tip_xy=tip, visible=tip is not None,
                                                score=score, source="gt-replay", flags=flags)
                    apply_proposal(s, rec, frame_id=frame.id, run_id=run.id)

    store.write(propose)
    plan = run_sample(store, SampleOptions(n=2, n_val=1, seed=5, frames_per_video=10, hard_fraction=0.4, batch="ing"))
    decisions = store.read(lambda s: {d.video_id: d for d in s.scalars(select(SamplingDecision))})
    names = {vid: name for vid, name, _w, _h in videos}
    for vid, d in decisions.items():
        assert d.reason["difficulty"] == pytest.approx(expected[names[vid]][0], abs=1e-4)
    assert sum(d.picked for d in decisions.values()) == 2
    assert sorted(d.split for d in decisions.values() if d.picked) == ["train", "val"]
    for d in plan.picked:
        sig = expected[d.name][1]
        n = len(sig)
        rows = store.read(lambda s, vid=d.video_id: s.execute(
            select(Frame.index, FrameSelection.reason).join(FrameSelection, FrameSelection.frame_id == Frame.id)
            .where(Frame.video_id == vid)).all())
        assert len(rows) == 10 and all(0 <= i < n for i, _ in rows)
        spread = sorted(i for i, r in rows if r == "spread")
        assert spread == sorted({int((j + 0.5) * n / 6) for j in range(6)})
        # the hardest frame (by the per-frame formula) is always picked as hard
        def frame_difficulty(row):
            parts = [1 - np.mean([s[0] for s in row])]
            ious = [s[1] for s in row if s[1] is not None]
            jumps = [s[2] for s in row if s[2] is not None]
            if ious:
                parts.append(1 - np.mean(ious))
            if jumps:
                parts.append(min(1.0, np.mean(jumps) / 20.0))
            parts.append(1.0 if any(s[3] for s in row) else 0.0)
            return float(np.mean(parts))

        hardest = max((i for i in range(n) if i not in spread), key=lambda i: (frame_difficulty(sig[i]), -i))
        assert (hardest, "hard") in rows
