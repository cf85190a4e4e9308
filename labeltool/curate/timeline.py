"""The timeline strip: the whole video's state at a glance, as one compact string (pure).

One **cell** per frame, four characters, so a 3,000-frame video is 12,000 characters and the
browser (``static/timeline.js``) draws it on a canvas and, after a save, repaints only the
cells whose characters changed:

1. the left tool's state, 2. the right tool's state, one of

   ====  ===========================================================================
   code  state (``LabelStatus`` of the label in the viewer's lane)
   ====  ===========================================================================
   ``t`` to do: proposed, or no label yet
   ``c`` corrected (saved by a person, not accepted yet: still to do)
   ``d`` done: accepted
   ``a`` absent (done: the tool is not in the frame)
   ``r`` rejected (done, unusable)
   ====  ===========================================================================

   upper case when a person marked the tool *occluded* (``T C D R``; never ``A``);
3. the **shade** ``0``-``9``: the frame's difficulty by the queue's one formula
   (:func:`labeltool.curate.queue.frame_hardness`, which includes a propagation's confidence:
   ``1 - propagation_confidence``), ``min(9, int(10 * hardness))``;
4. the **marks**, a hex digit of bits: :data:`SELECTED` (the sampler picked the frame),
   :data:`GOLD` (a gold frame, shown to leads and engineers only), :data:`DIFFICULT` (a person
   flagged the frame difficult), :data:`PROPAGATED` (a still-proposed label came from a
   propagation).

A frame is *low confidence* when it is unfinished and its hardness is at least
:data:`LOW_CONFIDENCE` (shade ``>= LOW_SHADE``); ``l`` / ``shift+l`` on the page jump to the
next / previous one (:func:`next_low_confidence` is the rule, the browser applies it to the
cells it holds).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property

from labeltool.curate.queue import FrameItem
from labeltool.record import TOOLS, frame_done

STATE_CODES = {None: "t", "proposed": "t", "corrected": "c", "accepted": "d", "absent": "a", "rejected": "r"}
CODE_STATUS = {"t": "proposed", "c": "corrected", "d": "accepted", "a": "absent", "r": "rejected"}
SELECTED, GOLD, DIFFICULT, PROPAGATED = 1, 2, 4, 8
LOW_CONFIDENCE = 0.3  # hardness at or above which an unfinished frame counts as low confidence
LOW_SHADE = int(10 * LOW_CONFIDENCE)
CELL_CHARS = 4


@dataclass(frozen=True)
class Cell:
    """One frame of the strip (see the module docstring for the codes)."""

    left: str
    right: str
    shade: int
    marks: int

    @cached_property  # cells are immutable and shared by the items that hold them
    def code(self) -> str:
        return f"{self.left}{self.right}{self.shade}{self.marks:x}"

    @property
    def done(self) -> bool:
        """The frame is done, by the project's one rule (:func:`labeltool.record.frame_done`)."""
        return frame_done({"left": CODE_STATUS[self.left.lower()], "right": CODE_STATUS[self.right.lower()]})

    @property
    def low_confidence(self) -> bool:
        return not self.done and self.shade >= LOW_SHADE


def tool_code(status: str | None, occluded: bool) -> str:
    code = STATE_CODES[status]
    return code.upper() if occluded and code != "a" else code


def shade_of(hardness: float) -> int:
    return max(0, min(9, int(10 * float(hardness))))


def item_to_cell(item: FrameItem, *, gold: bool = False) -> Cell:
    marks = (SELECTED if item.selected else 0) | (GOLD if gold else 0) | (DIFFICULT if item.difficult else 0)
    marks |= PROPAGATED if item.propagated else 0
    left, right = (tool_code(item.status.get(t), t in item.occluded) for t in TOOLS)
    return Cell(left=left, right=right, shade=shade_of(item.hardness), marks=marks)


def timeline_cells(items: Sequence[FrameItem], *, gold: Iterable[int] = ()) -> list[Cell]:
    """The cells in frame order; ``gold`` holds the frame ids to mark gold (pass none to residents)."""
    gold_ids = set(gold)
    ordered = sorted(items, key=lambda it: it.index)
    return [item_to_cell(it, gold=True) if it.frame_id in gold_ids else it.timeline_cell for it in ordered]


def encode(cells: Sequence[Cell]) -> str:
    return "".join(c.code for c in cells)


def decode(text: str) -> list[Cell]:
    """Cells back from :func:`encode` (raises ``ValueError`` naming a damaged cell)."""
    if len(text) % CELL_CHARS:
        raise ValueError(f"a timeline has {CELL_CHARS} characters per frame, got {len(text)}")
    out = []
    for i in range(0, len(text), CELL_CHARS):
        left, right, shade, marks = text[i:i + CELL_CHARS]
        if left.lower() not in "tcdar" or right.lower() not in "tcdar" or not shade.isdigit():
            raise ValueError(f"frame {i // CELL_CHARS}: {text[i:i + CELL_CHARS]!r} is not a timeline cell")
        out.append(Cell(left=left, right=right, shade=int(shade), marks=int(marks, 16)))
    return out


def changed_frames(old: str, new: str) -> list[int]:
    """Frames whose cells differ (what the browser repaints after a save); all when the length changed."""
    if len(old) != len(new):
        return list(range(len(new) // CELL_CHARS))
    return [i // CELL_CHARS for i in range(0, len(new), CELL_CHARS) if old[i:i + CELL_CHARS] != new[i:i + CELL_CHARS]]


def next_low_confidence(cells: Sequence[Cell], current: int, step: int = +1) -> int | None:
    """The next (``step=+1``) or previous (``-1``) low-confidence frame after ``current``, wrapping
    around the video; ``None`` when there is none (other than ``current``)."""
    n = len(cells)
    for k in range(1, n):
        i = (current + step * k) % n
        if cells[i].low_confidence:
            return i
    return None

