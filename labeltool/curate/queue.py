"""The work queue: which videos a person sees, and in which order frames come up for correction.

- Residents see the videos of their active :class:`~labeltool.store.models.Assignment`
  rows and edit that assignment's label lane; engineers and leads see every video (lane 0;
  see :mod:`labeltool.curate.users`).
- Videos: those picked by the sampler (latest :class:`SamplingDecision` per video) first,
  then by name.
- Frames: the sampler's :class:`FrameSelection` frames first (those of the newest batch
  that selected frames of the video before older ones: after ``labeltool sample --rank
  uncertainty``, the frames the latest model is least sure of), then the rest; inside each
  group the hardest first, by the sampler's one difficulty formula over the labels still
  proposed (:func:`frame_hardness`: low proposer score, low ``iou_prev``, large
  ``tip_jump_px``, a lost tool), ties by frame index. A frame is *done* when every tool's
  label is done (:func:`labeltool.record.frame_done`, ``LabelStatus.DONE``: accepted,
  rejected or absent).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from sqlalchemy.orm import Session

from labeltool.curate import service
from labeltool.curate.users import SCORED_ROLES, SessionUser, gold_lane, lane_for
from labeltool.record import DIFFICULT, OCCLUDED, TOOLS, LabelStatus, frame_done
from labeltool.sample.service import picked_video_ids
from labeltool.sample.strata import ProposalSignal, frame_difficulty
from labeltool.store import assignments
from labeltool.store.gold import gold_frame_ids
from labeltool.store.videos import list_videos


@dataclass(frozen=True)
class VideoItem:
    video_id: int
    name: str
    lane: int
    picked: bool
    frames: int
    done: int

    @property
    def label(self) -> str:
        mark = "★ " if self.picked else ""
        return f"{mark}{self.name} · {self.done}/{self.frames} done"


@dataclass(frozen=True)
class FrameItem:
    index: int
    frame_id: int
    selected: bool
    hardness: float
    status: dict[str, str | None]
    difficult: bool = False                 # a person flagged the frame difficult (in this lane)
    occluded: frozenset[str] = frozenset()  # tools a person marked occluded
    propagated: bool = False                # a still-proposed label of it came from a propagation
    newest: bool = False                    # selected by the newest sampling batch with frames of this video

    @cached_property  # an item never changes (a changed frame gets a new item): worked out once
    def done(self) -> bool:
        return frame_done(self.status)

    @cached_property
    def timeline_cell(self) -> Any:
        """Its :class:`~labeltool.curate.timeline.Cell` without the gold mark (worked out once)."""
        from labeltool.curate.timeline import item_to_cell

        return item_to_cell(self)


def frame_hardness(signals: Sequence[ProposalSignal], selection_difficulty: float | None = None) -> float:
    """How likely a frame needs correction, in ``[0, 1]`` (1 = hardest).

    The sampler's one difficulty formula (:func:`labeltool.sample.strata.frame_difficulty`)
    over the frame's still-proposed labels, and at least the difficulty the sampler selected
    the frame with; 0 when nothing is known.
    """
    h = frame_difficulty(signals) or 0.0
    if selection_difficulty is not None:
        h = max(h, min(1.0, float(selection_difficulty)))
    return float(h)


def visible_videos(session: Session, user: SessionUser) -> list[VideoItem]:
    """The videos ``user`` may open, sampled ones first (done counts of all of them in one query;
    a resident's videos with gold frames count those frames in the resident's own gold lane)."""
    if user.sees_all_videos:
        own = assignments.user_lanes(session, user.id)
        videos = [(v, own.get(v.id, 0)) for v in list_videos(session)]
    else:
        videos = assignments.assigned_videos(session, user.id)
    picked = picked_video_ids(session)
    done = service.done_frame_counts(session)
    gold_videos = service.gold_video_ids(session) if user.role in SCORED_ROLES else set()
    items = [
        VideoItem(video_id=v.id, name=v.name, lane=lane, picked=v.id in picked, frames=v.frame_count,
                  done=(sum(1 for it in frame_items_for(session, user, v.id) if it.done) if v.id in gold_videos
                        else done.get((v.id, lane), 0)))
        for v, lane in videos
    ]
    return sorted(items, key=lambda it: (not it.picked, it.name))


PICKER_LIMIT = 100  # videos the picker lists at once; "find" narrows the rest down


def pick_list(items: Sequence[VideoItem], text: str = "", *, limit: int = PICKER_LIMIT,
              keep: int | None = None) -> list[VideoItem]:
    """The videos a picker lists: those whose name holds ``text`` (any case), in queue order,
    at most ``limit``, and video ``keep`` (the one open) even when it does not match."""
    needle = text.strip().lower()
    found = [it for it in items if needle in it.name.lower()][:limit]
    if keep is not None and all(it.video_id != keep for it in found):
        found += [it for it in items if it.video_id == keep]
    return found


def _items(
    frames: Sequence[tuple[int, int]], selected: dict[int, float | None], newest: Collection[int],
    states: Sequence[tuple], proposals: Sequence[tuple], lane: int,
) -> list[FrameItem]:
    """Frame items of ``frames`` from their label states and (lane 1+) proposals (pure)."""
    index_of = dict(frames)
    status: dict[int, dict[str, str | None]] = {}
    signals: dict[int, dict[str, ProposalSignal]] = {}  # what is still the machine's, per frame and tool
    marks: dict[int, dict[str, Any]] = {}  # a person's flags, per frame: difficult, occluded tools

    def signal(frame_id: int, tool: str, score: float | None, flags: Any) -> None:
        signals.setdefault(frame_id, {})[tool] = ProposalSignal.from_flags(
            frame_index=index_of[frame_id], tool=tool, score=score, flags=flags if isinstance(flags, dict) else {})

    for frame_id, tool, st, score, flags in states:
        if frame_id not in index_of:
            continue
        status.setdefault(frame_id, {})[tool] = st
        flags = flags if isinstance(flags, dict) else {}
        if flags.get(DIFFICULT) or flags.get(OCCLUDED):
            mark = marks.setdefault(frame_id, {"difficult": False, "occluded": set()})
            mark["difficult"] = mark["difficult"] or bool(flags.get(DIFFICULT))
            if flags.get(OCCLUDED):
                mark["occluded"].add(tool)
        if st == LabelStatus.PROPOSED.value:
            signal(frame_id, tool, score, flags)
    if lane > 0:  # a second annotator starts from the machine proposals: rank by the newest ones
        for frame_id, tool, score, flags in proposals:
            if frame_id in index_of and status.get(frame_id, {}).get(tool) is None:
                signal(frame_id, tool, score, flags)
    return [
        FrameItem(
            index=index, frame_id=frame_id, selected=frame_id in selected,
            hardness=frame_hardness(list(signals.get(frame_id, {}).values()), selected.get(frame_id)),
            status={t: status.get(frame_id, {}).get(t) for t in TOOLS},
            difficult=marks.get(frame_id, {}).get("difficult", False),
            occluded=frozenset(marks.get(frame_id, {}).get("occluded", ())),
            propagated=any(s.propagation_confidence is not None for s in signals.get(frame_id, {}).values()),
            newest=frame_id in newest,
        )
        for frame_id, index in frames
    ]


def frame_items(session: Session, video_id: int, lane: int, frame_ids: Collection[int] | None = None) -> list[FrameItem]:
    """Every frame of a video (or those of ``frame_ids``) with its label status and hardness, in frame order."""
    frames = service.frame_indices(session, video_id)
    if frame_ids is not None:
        wanted = set(frame_ids)
        frames = [(f, i) for f, i in frames if f in wanted]
    selected, newest = service.selections(session, video_id)
    return _items(frames, selected, newest, service.label_states(session, video_id, lane, frame_ids),
                  service.proposal_signals(session, video_id, frame_ids) if lane > 0 else [], lane)


def frame_items_for(session: Session, user: SessionUser, video_id: int,
                    cache: QueueCache | None = None) -> list[FrameItem]:
    """:func:`frame_items` as ``user`` sees them (access checked): in their lane (through ``cache``
    when given), and, for a resident, gold frames in their own gold lane
    (:func:`labeltool.curate.users.frame_lane`), unmarked."""
    lane = lane_for(session, user, video_id)
    items = cache.items(session, video_id, lane) if cache is not None else frame_items(session, video_id, lane)
    gold = gold_frame_ids(session, video_id) if user.role in SCORED_ROLES else set()
    if not gold:
        return items
    mine = {it.frame_id: it for it in frame_items(session, video_id, gold_lane(user.id), gold)}
    return [mine.get(it.frame_id, it) for it in items]


@dataclass
class _Entry:
    frames: list[tuple[int, int]]
    selected: dict[int, float | None]
    newest: set[int]
    proposals: int
    versions: dict[tuple[int, str], int]
    items: dict[int, FrameItem]
    summary: tuple[int, int, Any] = (0, 0, None)  # service.label_version_summary the versions match


class QueueCache:
    """:func:`frame_items` that re-reads only the frames whose labels changed since the last call.

    Per (video, lane) it keeps the items and the label versions they were computed from. Each
    call reads one aggregate of the versions (count, sum, newest ``updated_at``; versions only
    grow), and when it moved, the versions of the labels saved since the newest one it knew;
    if those account for the whole change of the sum (they do unless a writer's clock lagged),
    only they are compared, else every version of the video is read again. It also reads the
    sampler's selections and, in lane 1+, the number of proposals; frames whose labels have
    another version (anyone's change, a proposer's) are recomputed, and a new selection or
    proposal recomputes the video. The answer is always what :func:`frame_items` would give on
    the same snapshot.
    """

    def __init__(self, size: int = 32) -> None:
        self.size = size
        self._entries: OrderedDict[tuple[int, int], _Entry] = OrderedDict()
        self._lock = threading.Lock()

    def items(self, session: Session, video_id: int, lane: int) -> list[FrameItem]:
        key = (int(video_id), int(lane))
        selected, newest = service.selections(session, video_id)
        proposals = service.proposal_count(session, video_id) if lane > 0 else 0
        with self._lock:
            entry = self._entries.get(key)
        summary = service.label_version_summary(session, video_id, lane)
        versions, moved = _versions(session, video_id, lane, entry, summary)
        if entry is None or entry.selected != selected or entry.newest != newest or entry.proposals != proposals:
            frames = entry.frames if entry is not None else service.frame_indices(session, video_id)
            states = service.label_states(session, video_id, lane)
            props = service.proposal_signals(session, video_id) if lane > 0 else []
            entry = _Entry(frames, selected, newest, proposals, versions,
                           {it.frame_id: it for it in _items(frames, selected, newest, states, props, lane)}, summary)
        else:
            if moved is None:  # every version was read again: compare them all
                moved = {k for k, v in versions.items() if entry.versions.get(k) != v} | (entry.versions.keys() - versions)
            changed = sorted({f for f, _t in moved})
            if changed:
                index_of = dict(entry.frames)
                part = [(f, index_of[f]) for f in changed if f in index_of]
                states = service.label_states(session, video_id, lane, frame_ids=changed)
                props = service.proposal_signals(session, video_id, frame_ids=changed) if lane > 0 else []
                items = dict(entry.items)
                items.update((it.frame_id, it) for it in _items(part, selected, newest, states, props, lane))
                entry = _Entry(entry.frames, selected, newest, proposals, versions, items, summary)
            else:
                entry = _Entry(entry.frames, selected, newest, proposals, versions, entry.items, summary)
        with self._lock:
            self._entries[key] = entry
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)
        return [entry.items[f] for f, _index in entry.frames]


def _versions(session: Session, video_id: int, lane: int, entry: _Entry | None,
              summary: tuple[int, int, Any]) -> tuple[dict[tuple[int, str], int], set | None]:
    """The video's label versions in ``lane`` and the (frame, tool) keys that moved (``None``:
    every version was read again, compare them all); read in full only when the cached ones
    cannot be brought up to date from the labels saved since (see :class:`QueueCache`)."""
    if entry is None or entry.summary[2] is None or summary[0] != entry.summary[0]:
        return service.label_versions(session, video_id, lane), None
    if summary == entry.summary:
        return entry.versions, set()
    since = service.label_versions_since(session, video_id, lane, entry.summary[2])
    if any(k not in entry.versions for k in since) or sum(v - entry.versions[k] for k, v in since.items()) != (
            summary[1] - entry.summary[1]):
        return service.label_versions(session, video_id, lane), None  # a change older than the newest seen
    return {**entry.versions, **since}, {k for k, v in since.items() if entry.versions[k] != v}


def queue_order(items: list[FrameItem]) -> list[FrameItem]:
    """Selected frames first (the newest batch's before older ones), then the rest; hardest first
    inside each group."""
    return sorted(items, key=lambda it: (not it.selected, not it.newest, -it.hardness, it.index))


def next_unfinished(items: list[FrameItem], current_index: int | None = None) -> FrameItem | None:
    """The first unfinished frame in queue order, skipping ``current_index``."""
    for it in queue_order(items):
        if not it.done and it.index != current_index:
            return it
    return None
