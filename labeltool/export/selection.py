"""Which labels an export holds: lane 0, curated statuses, whole videos per split.

Rules (every format shares them), in the project's vocabulary (:mod:`labeltool.record`):

- only lane 0 (the curated label) is read; rejected labels are never exported;
- by default an export takes exactly the *done* frames the queue and the dashboard count
  (``LabelStatus.DONE``), with their ``LabelStatus.EXPORTABLE`` labels: ``accepted`` tools
  become instances, ``absent`` tools make the frame a known negative for them. A done frame
  with a ``rejected`` tool is left out and counted (the tool is there without a usable mask);
- a label is *included* when its status is in :attr:`ExportFilters.statuses` (default
  ``accepted``; ``--status corrected`` adds corrections nobody has accepted yet,
  ``--include-proposed`` adds ``proposed`` pseudo-labels). ``absent`` is always a decision;
  an included label with an empty mask counts the same way;
- a frame is exported when **both** tools are decided (included or absent), because a tool
  missing from a training image teaches the model that it is background. ``allow_partial``
  also exports frames where only one tool is decided (a rejected tool counts as undecided),
  if that tool has an instance;
- the split is the video's (``Video.split``, set by ``labeltool sample``), so every frame of a
  video lands on one side; ``split_all`` puts every selected video in one split;
- a frame flagged *difficult* is exported like any other and listed in the manifest; an
  *occluded* tool is an instance whose tip keypoint is not visible (see :mod:`labeltool.curate.flags`).
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from labeltool.record import TOOLS, LabelRecord, LabelStatus, frame_difficult
from labeltool.store.db import StoreError
from labeltool.store.models import SPLITS

if TYPE_CHECKING:
    from labeltool.store.models import Frame, Video

EXPORTABLE_STATUSES = (LabelStatus.ACCEPTED, LabelStatus.CORRECTED, LabelStatus.PROPOSED)  # --status choices
# The default: the exportable done labels (absent tools are always kept as negatives).
DEFAULT_STATUSES = tuple(sorted(LabelStatus.EXPORTABLE - {LabelStatus.ABSENT}))  # (accepted,)
CLASS_NAMES = {"left": "left_tool", "right": "right_tool"}
SINGLE_CLASS_NAME = "tool"
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def frame_stem(video_name: str, frame_index: int) -> str:
    """The file stem of a frame in every export: ``<video, unsafe characters as _>_<index:06d>``."""
    return f"{_SAFE.sub('_', video_name)}_{frame_index:06d}"


class ExportError(StoreError):
    """An export that cannot be made as asked; the message names the fix.

    A :class:`StoreError` subclass so the CLI prints it as one line.
    """


@dataclass(frozen=True)
class ExportFilters:
    """What to export. ``statuses`` hold :class:`LabelStatus` values other than absent/rejected."""

    statuses: tuple[LabelStatus, ...] = DEFAULT_STATUSES
    include_proposed: bool = False
    videos: tuple[str, ...] = ()
    split_all: str | None = None
    single_class: bool = False
    allow_partial: bool = False

    def __post_init__(self) -> None:
        statuses = tuple(LabelStatus(s) for s in self.statuses)
        bad = [s.value for s in statuses if s not in EXPORTABLE_STATUSES]
        if bad:
            raise ExportError(
                f"status {', '.join(bad)} cannot be exported; choose from "
                f"{', '.join(s.value for s in EXPORTABLE_STATUSES)} (absent tools are always kept as negatives)"
            )
        if self.include_proposed and LabelStatus.PROPOSED not in statuses:
            statuses = (*statuses, LabelStatus.PROPOSED)
        if not statuses:
            raise ExportError("no status selected; pass --status accepted (the default) or --include-proposed")
        object.__setattr__(self, "statuses", tuple(sorted(set(statuses), key=EXPORTABLE_STATUSES.index)))
        if self.split_all is not None and self.split_all not in SPLITS:
            raise ExportError(f"--split-all must be one of {', '.join(SPLITS)}, got {self.split_all!r}")

    @property
    def class_names(self) -> list[str]:
        return [SINGLE_CLASS_NAME] if self.single_class else [CLASS_NAMES[t] for t in TOOLS]

    def class_id(self, tool: str) -> int:
        return 0 if self.single_class else TOOLS.index(tool)

    def to_dict(self) -> dict:
        return {
            "statuses": [s.value for s in self.statuses],
            "include_proposed": self.include_proposed,
            "videos": sorted(self.videos),
            "split_all": self.split_all,
            "single_class": self.single_class,
            "allow_partial": self.allow_partial,
            "lane": 0,
        }


@dataclass(frozen=True)
class ExportItem:
    """One exported frame: where it lives, its split and file stem, its decided labels."""

    frame_id: int
    video_name: str
    frame_index: int
    source_index: int
    split: str
    size_hw: tuple[int, int]
    labels: dict[str, LabelRecord]  # tool -> included or absent label (only decided tools)

    @property
    def stem(self) -> str:
        return frame_stem(self.video_name, self.frame_index)

    @property
    def difficult(self) -> bool:
        """The frame is flagged difficult (exported, and listed in the manifest)."""
        return frame_difficult(self.labels.values())

    def instances(self) -> list[LabelRecord]:
        """Labels that become instances: included status and a non-empty mask, in tool order."""
        return [
            self.labels[t] for t in TOOLS
            if t in self.labels and self.labels[t].status is not LabelStatus.ABSENT and not self.labels[t].is_empty
        ]


@dataclass
class ExportSelection:
    items: list[ExportItem]
    filters: ExportFilters
    skipped: Counter = field(default_factory=Counter)
    max_revision_id: int | None = None
    labels_not_exported: dict[str, int] = field(default_factory=dict)  # lane-0 labels left out, by status

    def splits(self) -> list[str]:
        present = {i.split for i in self.items}
        return [s for s in SPLITS if s in present]

    def items_in(self, split: str) -> list[ExportItem]:
        return [i for i in self.items if i.split == split]

    def labels(self) -> list[LabelRecord]:
        return [r for i in self.items for r in (i.labels[t] for t in TOOLS if t in i.labels)]


def _no_labels_message(filters: ExportFilters, counts: dict[str, int]) -> str:
    wanted = "/".join(s.value for s in filters.statuses)
    where = f" of video(s) {', '.join(filters.videos)}" if filters.videos else ""
    have = ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"
    hint = (
        "accept labels in the editor first, or pass --include-proposed to export pseudo-labels"
        if LabelStatus.PROPOSED not in filters.statuses
        else "run a proposer (labeltool propose) or label frames in the editor first"
    )
    return f"no {wanted} labels to export in lane 0{where} (labels in the store: {have}); {hint}"


def build_selection(
    filters: ExportFilters, videos: dict[int, Video], labels: list[tuple[Frame, LabelRecord]],
    *, status_counts: dict[str, int], max_revision_id: int | None,
) -> ExportSelection:
    """The selection from the lane-0 labels read for it (pure; see the module docstring).

    ``labels`` holds the decided (included or absent) and rejected labels of ``videos``, each
    with its frame; ``status_counts`` counts every lane-0 label of those videos by status.
    """
    per_frame: dict[int, tuple[Frame, dict[str, LabelRecord]]] = {}
    rejected: dict[int, set[str]] = {}
    for frame, record in labels:
        per_frame.setdefault(frame.id, (frame, {}))
        if record.status is LabelStatus.REJECTED:
            rejected.setdefault(frame.id, set()).add(record.tool)
        else:
            per_frame[frame.id][1][record.tool] = record

    skipped: Counter = Counter()
    chosen: list[tuple[Frame, dict[str, LabelRecord]]] = []
    for frame, decided in per_frame.values():
        if frame.id in rejected and not filters.allow_partial:
            if len(decided) + len(rejected[frame.id]) == len(TOOLS):  # done, but a tool has no usable label
                skipped["frames with a rejected tool"] += 1
            elif decided:
                skipped["frames with an undecided tool"] += 1
            continue
        if not decided:  # only rejected tools (allow_partial): nothing to export
            continue
        if len(decided) < len(TOOLS):
            if not filters.allow_partial:
                skipped["frames with an undecided tool"] += 1
                continue
            if all(r.status is LabelStatus.ABSENT or r.is_empty for r in decided.values()):
                skipped["frames whose only decided tool is absent"] += 1  # a negative for one tool only
                continue
        chosen.append((frame, decided))
    if not chosen:
        if skipped["frames with an undecided tool"]:
            raise ExportError(
                f"{skipped['frames with an undecided tool']} frames have selected labels but none has both "
                "tools decided; accept (or mark absent) the other tool too, or pass --allow-partial"
            )
        raise ExportError(_no_labels_message(filters, status_counts))

    no_split = sorted({videos[f.video_id].name for f, _ in chosen if videos[f.video_id].split is None})
    if no_split and filters.split_all is None:
        raise ExportError(
            f"video(s) {', '.join(no_split)} have no train/val split; run `labeltool sample` to assign "
            "splits by video, or pass --split-all train|val to put every video in one split"
        )
    items = []
    for frame, decided in chosen:
        video = videos[frame.video_id]
        items.append(
            ExportItem(
                frame_id=frame.id, video_name=video.name, frame_index=frame.index,
                source_index=frame.source_index, split=filters.split_all or video.split,
                size_hw=(video.height, video.width), labels=decided,
            )
        )
    items.sort(key=lambda i: (i.video_name, i.frame_index))
    stems = Counter(i.stem for i in items)
    clash = [s for s, c in stems.items() if c > 1]
    if clash:
        raise ExportError(
            f"video names map to the same file name ({clash[0]}); rename one of the videos so the "
            "names differ in letters, digits, '.', '_' or '-'"
        )
    exported = Counter(r.status.value for i in items for r in i.labels.values())
    not_selected = {k: v - exported.get(k, 0) for k, v in sorted(status_counts.items()) if v - exported.get(k, 0)}
    return ExportSelection(items=items, filters=filters, skipped=skipped, max_revision_id=max_revision_id,
                           labels_not_exported=not_selected)
