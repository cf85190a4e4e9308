"""The timeline strip as a pure function of the frame items: codes, marks, changed cells, low confidence."""

from __future__ import annotations

import pytest

from labeltool.curate import actions
from labeltool.curate.flags import set_difficult, set_occluded
from labeltool.curate.queue import FrameItem, frame_items
from labeltool.curate.timeline import (
    DIFFICULT,
    GOLD,
    PROPAGATED,
    SELECTED,
    Cell,
    changed_frames,
    decode,
    encode,
    next_low_confidence,
    timeline_cells,
)
from tests.curate.builders import stored_label


def item(index, left=None, right=None, hardness=0.0, **kw) -> FrameItem:
    return FrameItem(index=index, frame_id=100 + index, selected=kw.pop("selected", False), hardness=hardness,
                     status={"left": left, "right": right}, **kw)


@pytest.mark.parametrize(
    "frame, code",
    [
        (item(0), "tt00"),                                                  # nothing stored: to do, easy
        (item(0, "proposed", "corrected", hardness=0.47), "tc40"),          # shade = int(10 * hardness)
        (item(0, "accepted", "absent", hardness=1.0), "da90"),              # done frame, shade capped at 9
        (item(0, "rejected", "corrected", occluded=frozenset({"right"})), "rC00"),  # occluded: upper case
        (item(0, "accepted", "proposed", selected=True, difficult=True), f"dt0{SELECTED | DIFFICULT:x}"),
        (item(0, "proposed", "proposed", propagated=True, hardness=0.31), f"tt3{PROPAGATED:x}"),
    ],
)
def test_cells_encode_states_occlusion_shade_and_marks(frame, code):
    assert encode(timeline_cells([frame])) == code
    assert decode(code) == timeline_cells([frame])


def test_gold_is_marked_only_when_passed_and_cells_come_in_frame_order():
    frames = [item(2), item(0), item(1)]
    assert encode(timeline_cells(frames)) == "tt00" * 3
    gold = timeline_cells(frames, gold={101})
    assert [c.marks for c in gold] == [0, GOLD, 0]


def test_changed_frames_and_the_next_low_confidence_frame_wrap_around():
    strip = [Cell("t", "t", s, 0) for s in (0, 5, 1, 3, 0)] + [Cell("d", "d", 9, 0)]  # a done frame is never low
    assert [c.low_confidence for c in strip] == [False, True, False, True, False, False]
    assert next_low_confidence(strip, 1) == 3 and next_low_confidence(strip, 3) == 1
    assert next_low_confidence(strip, 0, -1) == 3 and next_low_confidence(strip, 2, -1) == 1
    assert next_low_confidence([Cell("t", "t", 0, 0)] * 3, 0) is None
    old = encode(strip)
    new = encode([*strip[:2], Cell("d", "d", 1, 0), *strip[3:]])
    assert changed_frames(old, new) == [2] and changed_frames(old, old) == []
    assert changed_frames(old, new + "tt00") == list(range(7))
    with pytest.raises(ValueError, match="not a timeline cell"):
        decode("tx00")


def test_frame_items_carry_the_flags_the_timeline_shows(ui_store, users, videos):
    rita, vid = users["rita"], videos["Suturing_B001"]
    set_difficult(ui_store, rita, vid, 3, actions.load_view(ui_store, rita, vid, 3).versions)
    set_occluded(ui_store, rita, vid, 4, "right", stored_label(ui_store, vid, 4, "right").version)
    items = {it.index: it for it in ui_store.read(lambda s: frame_items(s, vid, 0))}
    assert items[3].difficult and not items[4].difficult
    assert items[4].occluded == frozenset({"right"}) and items[3].occluded == frozenset()
    cells = timeline_cells(list(items.values()))
    assert cells[3].marks & DIFFICULT and cells[4].right == "C"
