"""The one label record every labeltool package passes around.

A :class:`LabelRecord` is one tool (left or right) in one frame: its mask as COCO compressed
RLE, the box and area derived from that mask, the tooltip pixel, visibility, a score, where
it came from (a proposer run or a person) and its curation status. Proposers produce it,
the store persists it, the UI edits it, the sampler and dashboard read its flags, exporters
and the 3D evaluation consume it. It validates itself once, on construction, so nothing
downstream re-checks shapes.

The vocabulary of curation is defined here, once, on :class:`LabelStatus`, and every view
uses it (the work queue, ``labeltool progress`` and the dashboard, label quality, the
export, the 3D evaluation, the sampler):

- ``LabelStatus.HUMAN`` = corrected, accepted, rejected, absent: a person has looked at the
  label. A proposal never replaces it; the sampler leaves such videos out.
- ``LabelStatus.DONE`` = accepted, rejected, absent: a person's final decision, nothing is
  left to do on the label. The queue, ``progress`` and the dashboard count these.
- ``LabelStatus.EXPORTABLE`` = accepted, absent: the done labels that carry a usable answer
  (an instance, or a known negative). What an export takes by default and what a model
  should be trained on.
- ``LabelStatus.HUMAN_MASK`` = corrected, accepted, absent: the mask and tip are a person's.
  Correction size, inter-annotator agreement and ``evaluate --labels accepted`` read these.

``corrected`` is *not* done: every brush stroke, tip click or refinement is saved at once as
``corrected``, so a corrected label may be half-way through; accepting it says it is
finished. A **frame** is done when every tool's label is done (:func:`frame_done`): the
queue stops listing it, progress counts it, and a default export writes it unless one of
its tools was rejected (a rejected label is final but unusable: the tool is in the frame
without a correct mask, so the frame can teach neither tool).
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from labeltool.masks import RLE, check_rle, mask_to_rle, rle_area, rle_to_mask, rle_to_xyxy

TOOLS: tuple[str, str] = ("left", "right")


class LabelStatus(str, enum.Enum):
    """Curation status of one label, and the named sets of the vocabulary (module docstring)."""

    PROPOSED = "proposed"    # machine output, nobody has looked at it
    CORRECTED = "corrected"  # a person changed the mask or tip (and may not be finished)
    ACCEPTED = "accepted"    # a person confirmed it (possibly after correcting)
    REJECTED = "rejected"    # a person says the label is wrong and unusable
    ABSENT = "absent"        # a person says the tool is not in the frame

    # The named sets (assigned below the class, once its members exist).
    HUMAN: ClassVar[frozenset[LabelStatus]]
    DONE: ClassVar[frozenset[LabelStatus]]
    EXPORTABLE: ClassVar[frozenset[LabelStatus]]
    HUMAN_MASK: ClassVar[frozenset[LabelStatus]]

    @property
    def is_human(self) -> bool:
        return self in LabelStatus.HUMAN

    @property
    def is_done(self) -> bool:
        return self in LabelStatus.DONE

    @staticmethod
    def values(statuses: Iterable[LabelStatus]) -> list[str]:
        """The sorted string values of ``statuses`` (for SQL ``IN`` clauses and JSON)."""
        return sorted(LabelStatus(s).value for s in statuses)


LabelStatus.HUMAN = frozenset({LabelStatus.CORRECTED, LabelStatus.ACCEPTED, LabelStatus.REJECTED, LabelStatus.ABSENT})
LabelStatus.DONE = frozenset({LabelStatus.ACCEPTED, LabelStatus.REJECTED, LabelStatus.ABSENT})
LabelStatus.EXPORTABLE = frozenset({LabelStatus.ACCEPTED, LabelStatus.ABSENT})
LabelStatus.HUMAN_MASK = frozenset({LabelStatus.CORRECTED, LabelStatus.ACCEPTED, LabelStatus.ABSENT})
HUMAN_STATUSES = LabelStatus.HUMAN  # the older name

HUMAN_SOURCE = "human"  # ``LabelRecord.source`` of a label a person made or changed
NO_SOURCE = "none"      # ``LabelRecord.source`` of an empty placeholder: nothing stored, nothing proposed

# Flags a person sets (``LabelRecord.flags`` keys), kept through every later edit and proposal:
DIFFICULT = "difficult"  # the frame is hard to label (on both tools' labels): left out of 3D metrics and agreement
OCCLUDED = "occluded"    # the tool is in the scene but hidden: its tip is not visible, its mask may be partial


def frame_done(statuses: Mapping[str, LabelStatus | str | None]) -> bool:
    """Whether a frame is done: every tool's label is done (a tool without a label is not).

    ``statuses`` maps tool to status (a :class:`LabelStatus`, its value, or ``None``).
    """
    return all(statuses.get(t) is not None and LabelStatus(statuses[t]).is_done for t in TOOLS)


def frame_difficult(labels: Iterable[LabelRecord]) -> bool:
    """Whether a frame is flagged difficult: any of its labels (in one lane) carries the flag."""
    return any(r.flags.get(DIFFICULT) for r in labels)


def check_tool(tool: str, error: type[Exception] = ValueError) -> str:
    """``tool`` if it is ``"left"`` or ``"right"``, else raise ``error`` naming the choice."""
    if tool not in TOOLS:
        raise error(f"unknown tool {tool!r}; choose left or right")
    return tool


@dataclass(frozen=True)
class LabelRecord:
    """One tool's label in one frame.

    Attributes:
        tool: ``"left"`` or ``"right"`` (the PSM it belongs to).
        rle: COCO compressed RLE of the ``(H, W)`` mask, ``{"size": [H, W], "counts": str}``.
        tip_xy: tooltip pixel ``(x, y)`` in the stored frame, or ``None`` when unknown.
        visible: whether the tool (its tip) is visible in the frame.
        score: proposer confidence in ``[0, 1]``; ``None`` for human labels.
        status: curation status.
        source: proposer name (``"classical"``, ``"florence-sam2"``, ...) or ``"human"``.
        run_id: the proposer run that produced it, if any.
        author: user name of the last human editor, if any.
        flags: per-frame signals (``tool_missing``, ``iou_prev``, ``tip_jump_px``, ...) and the flags a
            person sets: ``difficult`` (the frame) and ``occluded`` (the tool; then ``visible`` is False).
        version: optimistic-concurrency counter of the stored label (0 = not stored yet).
        frame_id / video_id / frame_index: where it lives, when known.
    """

    tool: str
    rle: RLE
    tip_xy: tuple[float, float] | None = None
    visible: bool = True
    score: float | None = None
    status: LabelStatus = LabelStatus.PROPOSED
    source: str = HUMAN_SOURCE
    run_id: int | None = None
    author: str | None = None
    flags: dict[str, Any] = field(default_factory=dict)
    version: int = 0
    frame_id: int | None = None
    video_id: int | None = None
    frame_index: int | None = None
    label_id: int | None = None

    def __post_init__(self) -> None:
        check_tool(self.tool)
        check_rle(self.rle)  # shape of the dict, counts alphabet, runs that fill the size exactly
        h, w = self.size_hw
        if not isinstance(self.status, LabelStatus):
            try:
                object.__setattr__(self, "status", LabelStatus(self.status))
            except ValueError:
                raise ValueError(
                    f"status {self.status!r} is not a label status; use one of "
                    f"{', '.join(s.value for s in LabelStatus)}"
                ) from None
        if self.tip_xy is not None:
            x, y = (float(v) for v in self.tip_xy)
            if not (np.isfinite(x) and np.isfinite(y)):
                raise ValueError(f"tip_xy must be finite, got {self.tip_xy}; pass tip_xy=None when the tip is unknown")
            if not (0 <= x < w and 0 <= y < h):
                raise ValueError(
                    f"tip_xy {self.tip_xy} is outside the {w}x{h} frame; "
                    "clip it to the frame or pass tip_xy=None"
                )
            object.__setattr__(self, "tip_xy", (x, y))
        if self.flags.get(OCCLUDED):
            if self.status is LabelStatus.ABSENT:
                raise ValueError("a tool marked absent is not in the scene, so it cannot be occluded; "
                                 "drop the occluded flag or the absent status")
            if self.visible:
                raise ValueError("an occluded tool's tip is not visible: pass visible=False with the occluded flag")
        if self.score is not None:
            s = float(self.score)
            if not (0.0 <= s <= 1.0) or not np.isfinite(s):
                raise ValueError(
                    f"score must lie in [0, 1], got {self.score}; pass the proposer's probability, "
                    "or score=None for a human label"
                )
            object.__setattr__(self, "score", s)

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_mask(cls, mask: np.ndarray, *, tool: str, **kwargs: Any) -> LabelRecord:
        """Build from a ``(H, W)`` bool/uint8 mask; box and area follow from the mask."""
        return cls(tool=tool, rle=mask_to_rle(mask), **kwargs)

    @classmethod
    def absent(cls, *, tool: str, size_hw: tuple[int, int], **kwargs: Any) -> LabelRecord:
        """A label for a tool that is not in the frame (empty mask, no tip)."""
        kwargs.setdefault("visible", False)
        return cls.from_mask(np.zeros(size_hw, dtype=bool), tool=tool, tip_xy=None, **kwargs)

    def with_changes(self, **changes: Any) -> LabelRecord:
        """A validated copy with some fields replaced (``mask=`` re-encodes the RLE)."""
        if "mask" in changes:
            changes["rle"] = mask_to_rle(changes.pop("mask"))
        return replace(self, **changes)

    # -- derived ------------------------------------------------------------------------
    @property
    def size_hw(self) -> tuple[int, int]:
        return (int(self.rle["size"][0]), int(self.rle["size"][1]))

    @property
    def mask(self) -> np.ndarray:
        """The ``(H, W)`` bool mask (decoded on each access)."""
        return rle_to_mask(self.rle)

    @property
    def area(self) -> int:
        return rle_area(self.rle)

    @property
    def bbox_xyxy(self) -> tuple[float, float, float, float] | None:
        return rle_to_xyxy(self.rle)

    @property
    def is_empty(self) -> bool:
        return self.area == 0

    @property
    def occluded(self) -> bool:
        """The tool is in the scene but hidden (``flags["occluded"]``; ``visible`` is then False)."""
        return bool(self.flags.get(OCCLUDED))

    @property
    def tip_in_mask(self) -> bool | None:
        """Whether the tip pixel lies on the mask (``None`` without a tip)."""
        if self.tip_xy is None:
            return None
        x, y = int(self.tip_xy[0]), int(self.tip_xy[1])
        return bool(self.mask[y, x])

    def to_payload(self) -> dict[str, Any]:
        """JSON-safe snapshot of the label content (used in the revision history)."""
        return {
            "tool": self.tool,
            "rle": {"size": list(self.size_hw), "counts": self.rle["counts"]},
            "tip_xy": list(self.tip_xy) if self.tip_xy is not None else None,
            "visible": self.visible,
            "score": self.score,
            "status": self.status.value,
            "source": self.source,
            "run_id": self.run_id,
            "author": self.author,
            "flags": dict(self.flags),
        }

    @classmethod
    def from_payload(cls, payload: dict[str, Any], **kwargs: Any) -> LabelRecord:
        tip = payload.get("tip_xy")
        return cls(
            tool=payload["tool"],
            rle=payload["rle"],
            tip_xy=tuple(tip) if tip is not None else None,
            visible=payload.get("visible", True),
            score=payload.get("score"),
            status=payload.get("status", "proposed"),  # validated (with the fix) on construction
            source=payload.get("source", HUMAN_SOURCE),
            run_id=payload.get("run_id"),
            author=payload.get("author"),
            flags=payload.get("flags") or {},
            **kwargs,
        )
