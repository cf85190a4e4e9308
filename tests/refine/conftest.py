"""Refinement fixtures: one synthetic video's stored frames with its ground-truth masks and tips."""

from __future__ import annotations

import numpy as np
import pytest

B = "Suturing_B001"


@pytest.fixture(scope="module")
def frames(ingested_db, synth_dir):
    """Stored RGB frames of one video with its ground-truth masks and tips at stored indices."""
    from labeltool.store import Store
    from labeltool.store.videos import frame_rgb, get_frame, get_video
    from labeltool.synth import load_ground_truth

    store = Store.open(f"sqlite:///{ingested_db}", migrate=False)
    gt = load_ground_truth(synth_dir, B)

    def _read(s):
        v = get_video(s, B)
        out = []
        for i in range(v.frame_count):
            f = get_frame(s, v.id, i)
            out.append((frame_rgb(s, f.id), f.source_index))
        return out

    rows = store.read(_read)
    store.close()
    rgbs = [r for r, _ in rows]
    masks = np.stack([[gt.mask(src, t) for t in (0, 1)] for _, src in rows])  # (N, 2, H, W)
    tips = np.stack([gt.tip_xy[src] for _, src in rows])  # (N, 2, 2)
    return rgbs, masks, tips


@pytest.fixture(scope="session")
def tiny_sam2_video(tmp_path_factory):
    """A tiny randomly initialised SAM 2 video checkpoint (labeltool.propose.tiny), loaded as users load one."""
    from labeltool.propose.sam2_backend import Sam2Segmenter
    from labeltool.propose.tiny import save_sam2

    out = tmp_path_factory.mktemp("tiny-sam2-video")
    save_sam2(out, size="tiny")
    return Sam2Segmenter.from_pretrained(str(out), "cpu")
