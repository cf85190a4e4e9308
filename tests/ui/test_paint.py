"""The painter's wire format: run lengths both ways, and strokes the server refuses (with the fix)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from labeltool.ui.paint import MAX_RUNS, PaintError, PaintStroke, mask_to_runs, paint_ack_html, runs_to_mask


@pytest.mark.parametrize(
    "mask",
    [
        np.zeros((4, 5), bool),                                   # nothing painted: one background run
        np.ones((4, 5), bool),                                    # everything: an empty first run
        np.eye(4, 5, dtype=bool),                                 # runs across row ends
        np.random.default_rng(3).random((48, 64)) > 0.5,          # noise
    ],
)
def test_run_lengths_round_trip(mask):
    runs = mask_to_runs(mask)
    assert sum(runs) == mask.size and all(r >= 0 for r in runs)
    assert np.array_equal(runs_to_mask(runs, mask.shape), mask)


def _stroke(**changes) -> str:
    data = {"video_id": 1, "frame_index": 4, "frame_id": 9, "tool": "left", "version": 2, "size_hw": [4, 5],
            "runs": "3,4,13", "seq": 5}
    data.update(changes)
    return json.dumps(data)


def test_a_stroke_parses_to_its_mask_and_answers_with_its_sequence_number():
    stroke = PaintStroke.parse(_stroke())
    assert (stroke.frame_index, stroke.tool, stroke.version, stroke.seq) == (4, "left", 2, 5)
    assert stroke.mask().sum() == 4 and stroke.mask()[0, 3] and stroke.mask()[1, 1] and not stroke.mask()[1, 2]
    ack = paint_ack_html(stroke, version=3, saved=True)
    assert 'data-seq="5"' in ack and 'data-version="3"' in ack and 'data-saved="1"' in ack


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "sent no stroke"),                                               # nothing
        ("{not json", "cannot read"),                                         # damaged
        (_stroke(runs="3,x"), "cannot read"),                                 # not numbers
        (_stroke(tool="middle"), "unknown tool"),                             # no such tool
        (_stroke(runs="3,4"), "does not cover the 5x4 frame"),                # too short
        (_stroke(runs="-1,21"), "does not cover"),                            # negative run
        (_stroke(size_hw=[0, 5], runs=""), "claims a 5x0 frame"),             # no frame
        (_stroke(size_hw=[500, 401], runs=",".join(["1"] * (MAX_RUNS + 500))), "it is noise"),  # a checkerboard
    ],
)
def test_strokes_the_server_cannot_use_are_refused_with_the_fix(text, message):
    with pytest.raises(PaintError, match=message):
        PaintStroke.parse(text)
