"""Gold frames (quality control): frames whose lane-0 labels are the reference residents are scored against.

CVAT calls them ground-truth or honeypot frames: a few per cent of the frames, mixed into the
residents' work, unmarked.

- **Marking.** A lead marks frames (``labeltool gold add --video V --frames 3,10-12``, or the
  page's *Mark gold* button) or ``labeltool sample --gold 10%`` picks them, spread over each
  video. A frame qualifies when both tools' lane-0 labels are a person's finished answer
  (:data:`REFERENCE`: accepted or absent); the reference is the *live* lane-0 label, so a lead
  who fixes it fixes the reference.
- **Lanes.** A resident labels a gold frame in a lane of their own, :func:`gold_lane`
  (``GOLD_LANE_OFFSET + user id``), which, like a second annotator's lane, starts from the
  newest machine proposal: whatever lane the resident holds for the video (lane 0 included),
  what they see on a gold frame is the machine's proposal and their own edits, never the
  reference. :func:`frame_lane` is the one rule every per-frame read and write of
  :mod:`labeltool.curate` goes through; the queue and timeline show the resident's gold-lane
  state for those frames (:func:`labeltool.curate.queue.frame_items_for`) and nothing marks them.
  Engineers and leads see and edit lane 0 (the reference) as usual.
- **Scores** are :mod:`labeltool.review.gold` (the lead's dashboard, *Gold* section). Gold
  lanes are never exported and never count as a second annotation.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

import numpy as np
from sqlalchemy.orm import Session

from labeltool.curate.actions import ActionError
from labeltool.curate.users import GOLD_LANE_OFFSET, SessionUser, frame_lane, gold_lane, is_gold_lane
from labeltool.record import TOOLS, LabelStatus
from labeltool.store import Store, StoreError, gold as gold_store
from labeltool.store.labels import labels_of_frame
from labeltool.store.videos import get_frame, get_video

REFERENCE = LabelStatus.EXPORTABLE  # a reference label: a person's accepted mask, or "absent"
__all__ = ["GOLD_LANE_OFFSET", "REFERENCE", "frame_lane", "gold_lane", "is_gold_lane", "mark_from_page", "mark_gold",
           "listing", "parse_frames", "pick_gold", "timeline_gold", "timeline_gold_in",
           "unmark_gold"]


def parse_frames(text: str) -> list[int]:
    """``"3,5,10-12"`` → ``[3, 5, 10, 11, 12]`` (raises ``ValueError`` naming the bad part)."""
    out: list[int] = []
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if m is None:
            raise ValueError(f"{part!r} is not a frame number or range; write e.g. 3,5,10-12")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a:
            raise ValueError(f"{part!r}: a range runs from low to high, e.g. {b}-{a}")
        out.extend(range(a, b + 1))
    if not out:
        raise ValueError("no frames given; write e.g. --frames 3,5,10-12")
    return sorted(set(out))


def _not_reference(session: Session, frame) -> list[str]:
    labels = labels_of_frame(session, frame, 0, TOOLS)
    return [f"{t} is {labels[t].status.value if t in labels else 'not labelled'}" for t in TOOLS
            if t not in labels or labels[t].status not in REFERENCE]


def mark_gold(store: Store, video: str | int, frames: Sequence[int], *, added_by: str | None,
              source: str = "manual") -> list[int]:
    """Mark ``frames`` (indices) of ``video`` (name or id) gold; returns the indices newly marked.

    Refuses, naming each frame and the fix, when a frame does not exist or its lane-0 labels are
    not a reference yet (nothing is marked then)."""

    def _tx(session: Session) -> list[int]:
        vid = get_video(session, video if isinstance(video, str) else int(video))
        problems, ids = [], {}
        for index in frames:
            try:
                frame = get_frame(session, vid.id, int(index))
            except StoreError as exc:  # the store names the valid range
                problems.append(f"frame {index}: {exc}")
                continue
            bad = _not_reference(session, frame)
            if bad:
                problems.append(f"frame {index}: {', '.join(bad)}")
            ids[frame.id] = frame.index
        if problems:
            raise ActionError(f"cannot mark gold in {vid.name}: " + "; ".join(problems)
                              + ". A gold frame's lane-0 labels are the reference: correct and accept both tools "
                              "(or mark them absent) first")
        new = gold_store.add_gold_frames(session, ids, added_by=added_by, source=source)
        return sorted(ids[f] for f in new)

    return store.write(_tx)


def timeline_gold(store: Store, user: SessionUser, video_id: int) -> set[int]:
    """Gold frame ids of a video to mark on the timeline: for leads and engineers; none for residents."""
    if not user.sees_all_videos:
        return set()
    return store.read(lambda session: timeline_gold_in(session, user, video_id))


def timeline_gold_in(session: Session, user: SessionUser, video_id: int) -> set[int]:
    """:func:`timeline_gold` inside the caller's transaction (no query for residents)."""
    return gold_store.gold_frame_ids(session, int(video_id)) if user.sees_all_videos else set()


def mark_from_page(store: Store, user: SessionUser, video_id: int, frame_index: int) -> str:
    """The page's *Mark gold* (leads only, checked here): mark the frame on screen."""
    if user.role != "lead":
        raise ActionError("only a lead marks gold frames")
    new = mark_gold(store, int(video_id), [int(frame_index)], added_by=user.name)
    return f"frame {frame_index} is gold" + ("" if new else " (it already was)")


def pick_gold(store: Store, fraction: float, *, seed: int = 0, videos: Iterable[str] | None = None,
              added_by: str | None = None) -> dict[str, list[int]]:
    """``labeltool sample --gold``: mark ``fraction`` of each video's frames gold (rounded, at least
    one), spread evenly over the frames that qualify; returns video name → indices marked."""
    if not 0.0 < float(fraction) <= 0.5:
        raise ValueError(f"--gold takes a share of the frames from 0 to 50%, got {fraction:.0%}")
    rng = np.random.default_rng(seed)
    wanted = set(videos) if videos is not None else None

    def _tx(session: Session) -> dict[str, list[int]]:
        from labeltool.store.videos import list_videos

        out: dict[str, list[int]] = {}
        have = gold_store.gold_frame_ids(session)
        for vid in list_videos(session):
            if wanted is not None and vid.name not in wanted:
                continue
            frames = [get_frame(session, vid.id, i) for i in range(vid.frame_count)]
            ok = [f for f in frames if f.id not in have and not _not_reference(session, f)]
            n = max(1, round(float(fraction) * vid.frame_count)) - sum(1 for f in frames if f.id in have)
            if n <= 0 or not ok:
                continue
            n = min(n, len(ok))
            edges = np.linspace(0, len(ok), n + 1)  # one pick per equal slice: spread over the video
            chosen = [ok[int(rng.integers(int(a), max(int(a) + 1, int(b))))] for a, b in zip(edges[:-1], edges[1:])]
            gold_store.add_gold_frames(session, [f.id for f in chosen], added_by=added_by, source="sample")
            out[vid.name] = sorted(f.index for f in chosen)
        return out

    return store.write(_tx)


def unmark_gold(store: Store, video: str, frames: Sequence[int]) -> int:
    """Unmark gold frames of ``video``; returns how many were gold."""

    def _tx(session: Session) -> int:
        vid = get_video(session, video)
        ids = [get_frame(session, vid.id, int(i)).id for i in frames]
        return gold_store.remove_gold_frames(session, ids)

    return store.write(_tx)


def listing(store: Store) -> list[dict]:
    """Every gold frame: ``video``, ``frame``, ``added_by``, ``source``."""
    rows = store.read(gold_store.gold_listing)
    return [{"video": v, "frame": i, "added_by": a, "source": s} for v, i, _f, a, s in rows]
