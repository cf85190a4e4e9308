"""``labeltool assign``: spread picked videos over residents, balanced by frames to annotate.

Balancing is greedy LPT (longest processing time first): videos sorted by their frame count
(largest first, then by name), each given to the resident with the smallest load so far
(ties: the resident listed first). A video's load is the number of frames its sampling
batch selected (``FrameSelection``), or all its frames when none were selected. Videos that
already have an active assignment in the lane keep it, and their frames count towards
their resident's load. One person never holds the same video in two lanes (lane 1 is an
independent second annotation for inter-annotator agreement).

Reassigning deactivates the current assignment (rows are kept, ``active = False``) and
activates one for the new resident, in one transaction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from sqlalchemy.orm import Session

from labeltool.sample.service import SampleError, latest_decisions, selected_frame_count
from labeltool.store import assignments
from labeltool.store.users import get_user, user_name
from labeltool.store.videos import get_video


def lpt_assign(
    loads: Mapping[str, int],
    residents: Sequence[str],
    *,
    start: Mapping[str, int] | None = None,
    forbidden: Mapping[str, set[str]] | None = None,
) -> dict[str, str]:
    """``video -> resident`` by greedy LPT (pure; see the module docstring)."""
    if not residents:
        raise ValueError("name at least one resident")
    load = {r: int((start or {}).get(r, 0)) for r in residents}
    place = {r: i for i, r in enumerate(residents)}
    out: dict[str, str] = {}
    for video in sorted(loads, key=lambda v: (-loads[v], v)):
        allowed = [r for r in residents if r not in (forbidden or {}).get(video, set())]
        if not allowed:
            raise ValueError(
                f"every listed resident already annotates {video} in another lane; "
                "name another resident"
            )
        who = min(allowed, key=lambda r: (load[r], place[r]))
        out[video] = who
        load[who] += loads[video]
    return out


@dataclass
class AssignResult:
    lane: int
    new: dict[str, str] = field(default_factory=dict)    # video -> resident, written now
    kept: dict[str, str] = field(default_factory=dict)   # video -> resident, already assigned
    frames: dict[str, int] = field(default_factory=dict)  # video -> frames to annotate

    def loads(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for video, who in {**self.kept, **self.new}.items():
            out[who] = out.get(who, 0) + self.frames[video]
        return dict(sorted(out.items()))

    def rows(self) -> list[dict[str, object]]:
        both = {**self.kept, **self.new}
        return [
            {"video": v, "resident": both[v], "lane": self.lane, "frames": self.frames[v],
             "status": "new" if v in self.new else "kept"}
            for v in sorted(both)
        ]


def picked_video_frames(session: Session, batch: str | None = None) -> dict[int, int]:
    """``video_id -> frames to annotate`` for videos whose latest decision picked them."""
    latest = latest_decisions(session, batch)
    picked = {vid: d.batch for vid, d in latest.items() if d.picked}
    if not picked:
        where = f"in batch {batch!r}" if batch else "in this store"
        raise SampleError(f"no picked videos {where}; run `labeltool sample` first")
    out: dict[int, int] = {}
    for vid, b in sorted(picked.items()):
        n = selected_frame_count(session, b, vid)
        out[vid] = n if n else int(get_video(session, vid).frame_count)
    return out


def assign_videos(
    session: Session, residents: Sequence[str], *, lane: int = 0, batch: str | None = None
) -> AssignResult:
    """Assign every picked, not yet assigned video of ``lane`` (caller owns the transaction)."""
    if lane < 0:
        raise SampleError(f"--lane must be 0 (curated) or higher, got {lane}")
    names = list(dict.fromkeys(r.strip() for r in residents if r.strip()))
    if not names:
        raise SampleError("name at least one resident: --residents ana,ben")
    users = {n: get_user(session, n) for n in names}
    frames = picked_video_frames(session, batch)
    video_names = {vid: get_video(session, vid).name for vid in frames}
    active = assignments.active_assignments(session)
    result = AssignResult(lane=lane, frames={video_names[v]: n for v, n in frames.items()})
    forbidden: dict[str, set[str]] = {}
    start: dict[str, int] = {}
    for a in active:
        if a.video_id not in frames:
            continue
        vname, uname = video_names[a.video_id], user_name(session, a.user_id) or "?"
        if a.lane == lane:
            result.kept[vname] = uname
            start[uname] = start.get(uname, 0) + frames[a.video_id]
        else:
            forbidden.setdefault(vname, set()).add(uname)
    todo = {video_names[v]: n for v, n in frames.items() if video_names[v] not in result.kept}
    try:
        plan = lpt_assign(todo, names, start=start, forbidden=forbidden)
    except ValueError as exc:
        raise SampleError(str(exc)) from None
    by_name = {name: vid for vid, name in video_names.items()}
    for vname, uname in plan.items():
        assignments.activate(session, video_id=by_name[vname], user_id=users[uname].id, lane=lane)
        result.new[vname] = uname
    return result


def reassign_video(session: Session, video: str, to_user: str, *, lane: int = 0) -> tuple[str | None, str]:
    """Move ``video``'s active assignment in ``lane`` to ``to_user``; returns (old, new) names."""
    v = get_video(session, video)
    user = get_user(session, to_user)
    rows = assignments.active_assignments(session, v.id)
    other_lane = [a for a in rows if a.user_id == user.id and a.lane != lane]
    if other_lane:
        raise SampleError(
            f"{user.name} already annotates {v.name} in lane {other_lane[0].lane}; the two lanes "
            "need two different people, so pick another resident"
        )
    old = None
    for a in rows:
        if a.lane == lane and a.user_id != user.id:
            old = user_name(session, a.user_id)
            assignments.deactivate(session, a)
    assignments.activate(session, video_id=v.id, user_id=user.id, lane=lane)
    return old, user.name
