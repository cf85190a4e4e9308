"""The decoded-frame cache: the background prefetch holds exactly the stored frames asked for."""

from __future__ import annotations

import numpy as np

from labeltool.curate.frames import FrameCache
from labeltool.store.videos import frame_ids_at, frame_rgb


def test_prefetch_decodes_the_frames_at_these_indices_and_skips_those_held(ui_store, videos):
    video_id = videos["Suturing_B001"]
    cache = FrameCache(ui_store)
    ids = ui_store.read(lambda s: frame_ids_at(s, video_id, [1, 2, 3]))
    held = ui_store.read(lambda s: cache.get(s, ids[0]))  # already decoded: not read again
    cache.prefetch(video_id, [1, 2, 3, 10_000]).result(timeout=30)  # an index past the end is ignored
    with cache._lock:
        items = dict(cache._items)
    assert set(items) == set(ids) and items[ids[0]] is held
    for fid in ids:
        np.testing.assert_array_equal(items[fid], ui_store.read(lambda s, fid=fid: frame_rgb(s, fid)))
        assert not items[fid].flags.writeable
