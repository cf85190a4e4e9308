"""One tightest-fit box per tool from Florence-2's boxes (pure rules)."""

import pytest

from labeltool.propose.boxes import select_tool_boxes
from labeltool.propose.florence import parsed_to_detections, split_task

WH = (640, 480)
LEFT = (10.0, 0.0, 250.0, 200.0)
RIGHT = (400.0, 0.0, 640.0, 220.0)


@pytest.mark.parametrize(
    "boxes, previous, expect, dropped",
    [
        # two tools: the one further left in the image is the left tool
        ([RIGHT, LEFT], None, {"left": LEFT, "right": RIGHT}, {}),
        # a box around both tools (contains two boxes that barely overlap) is a merge
        ([LEFT, RIGHT, (0.0, 0.0, 640.0, 240.0)], None, {"left": LEFT, "right": RIGHT}, {"merged": 1}),
        # a looser duplicate of the left tool: the tightest box stays
        ([(0.0, 0.0, 270.0, 215.0), LEFT, RIGHT], None, {"left": LEFT, "right": RIGHT}, {"duplicate": 1}),
        # specks and whole-scene boxes are dropped by size
        ([(300.0, 300.0, 305.0, 304.0), (0.0, 0.0, 640.0, 480.0), LEFT], None, {"left": LEFT, "right": None},
         {"too_small": 1, "too_large": 1}),
        # one box, no history: the side of the frame decides
        ([RIGHT], None, {"left": None, "right": RIGHT}, {}),
        # one box near where the left tool was (although right of centre): it stays the left tool
        ([(330.0, 100.0, 420.0, 200.0)], {"left": (300.0, 90.0, 400.0, 190.0), "right": (500.0, 0.0, 640.0, 200.0)},
         {"left": (330.0, 100.0, 420.0, 200.0), "right": None}, {}),
        # a single box across the whole width touching both sides is a merge: both missing
        ([(0.0, 100.0, 640.0, 230.0)], None, {"left": None, "right": None}, {"merged": 1}),
        # three separate boxes: the two entering from the border win, the floating one goes
        ([LEFT, RIGHT, (280.0, 300.0, 360.0, 380.0)], None, {"left": LEFT, "right": RIGHT}, {"extra": 1}),
    ],
)
def test_select_tool_boxes(boxes, previous, expect, dropped):
    out = select_tool_boxes(boxes, WH, previous=previous)
    assert out.boxes == expect
    assert out.dropped == dropped


@pytest.mark.parametrize(
    "prompt, task, text",
    [
        ("surgical tools", "<OPEN_VOCABULARY_DETECTION>", "surgical tools"),  # plain text: open vocabulary
        ("<OD>", "<OD>", ""),  # a task token is used as written
        ("<CAPTION_TO_PHRASE_GROUNDING> two instruments", "<CAPTION_TO_PHRASE_GROUNDING>", "two instruments"),
    ],
)
def test_split_task(prompt, task, text):
    assert split_task(prompt) == (task, text)


def test_parsed_boxes_are_clipped_and_degenerate_ones_dropped():
    parsed = {"bboxes": [[-5, 10, 100, 500], [50, 50, 50.5, 80]], "bboxes_labels": ["tool", "tool"]}
    dets = parsed_to_detections(parsed, WH)
    assert [d.xyxy for d in dets] == [(0.0, 10.0, 100.0, 480.0)]
