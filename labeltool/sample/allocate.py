"""Proportional allocation of seats to strata, picks inside strata, the train/val split (pure).

Rules (all deterministic for a seed; input order never matters because everything is
sorted by name before the seeded generator is used):

- **Allocation** (:func:`allocate_seats`): seats are proportional to stratum size. When
  ``n`` is at least the number of non-empty strata, every stratum first gets one seat if its
  proportional quota is below one (repeated until every remaining quota is at least one),
  and the rest is shared by largest remainder (Hamilton's method). Ties between equal
  remainders are broken by the seeded generator. When ``n`` is smaller, plain largest
  remainder decides which strata get the seats. A stratum never gets more seats than it has
  videos.
- **Picks inside a stratum** (:func:`pick_videos`): members are ordered by a seeded, nested
  round-robin over the factors the stratum key left out (skill, then surgeon); seats are
  filled one at a time by the member whose left-out factors are least used in the sample so
  far, so the seats spread over skills and surgeons across the whole sample.
- **Split** (:func:`split_videos`): the validation seats are allocated the same way over
  the picked videos' split strata, then taken round-robin inside each; every other picked
  video is ``train``. A video is in exactly one split.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Candidate:
    """A video as the allocator sees it."""

    name: str
    stratum: str                # the allocation key
    group: tuple[str, ...] = ()  # finer keys spread round-robin inside the stratum, outermost first


@dataclass
class Picks:
    """What :func:`pick_videos` decided."""

    seats: dict[str, int]                     # stratum -> seats
    sizes: dict[str, int]                     # stratum -> candidates
    picked: list[str]                         # names, in the order they were picked
    rank: dict[str, int] = field(default_factory=dict)  # name -> 1-based place in its stratum's order


def seeded_rng(seed: int, purpose: str) -> random.Random:
    """An independent, reproducible generator per purpose (string seeds hash with SHA-512)."""
    return random.Random(f"labeltool-sample:{int(seed)}:{purpose}")


def allocate_seats(
    sizes: Mapping[str, int], n: int, *, rng: random.Random, min_one: bool = True
) -> dict[str, int]:
    """Seats per stratum summing to ``n`` (see the module docstring for the rule)."""
    total = sum(max(0, int(v)) for v in sizes.values())
    if n < 0:
        raise ValueError(f"cannot allocate a negative number of seats ({n})")
    if n > total:
        raise ValueError(f"cannot allocate {n} seats over {total} candidates")
    keys = sorted(k for k, v in sizes.items() if v > 0)
    tiebreak = {k: rng.random() for k in keys}
    seats = {k: 0 for k in sorted(sizes)}
    active, remaining = list(keys), n
    if min_one and n >= len(keys):
        while active:
            tot = sum(sizes[k] for k in active)
            small = [k for k in active if remaining * sizes[k] < tot]  # quota below one
            if not small:
                break
            for k in small:
                seats[k] = 1
            remaining -= len(small)
            active = [k for k in active if k not in small]
    if active and remaining:
        tot = sum(sizes[k] for k in active)
        quotas = {k: remaining * sizes[k] / tot for k in active}
        for k in active:
            seats[k] = math.floor(quotas[k] + 1e-9)
        left = remaining - sum(seats[k] for k in active)
        order = sorted(active, key=lambda k: (-(quotas[k] - seats[k]), tiebreak[k]))
        for k in order[:left]:
            seats[k] += 1
    return seats


def round_robin(members: Sequence[Candidate], *, rng: random.Random, depth: int = 0) -> list[Candidate]:
    """Shuffled, nested round-robin over the members' group keys (deterministic for ``rng``).

    Members are split by ``group[depth]``; the groups are shuffled and each is ordered the
    same way by ``group[depth + 1]``; then one member of each group is taken in turn.
    """
    members = sorted(members, key=lambda c: c.name)
    if all(len(c.group) <= depth for c in members):
        rng.shuffle(members)
        return members
    groups: dict[str, list[Candidate]] = {}
    for c in members:
        groups.setdefault(c.group[depth] if len(c.group) > depth else "", []).append(c)
    order = sorted(groups)
    rng.shuffle(order)
    ordered = {g: round_robin(groups[g], rng=rng, depth=depth + 1) for g in order}
    out: list[Candidate] = []
    for i in range(max(len(v) for v in ordered.values())):
        out.extend(ordered[g][i] for g in order if i < len(ordered[g]))
    return out


def _check_unique(candidates: Sequence[Candidate]) -> None:
    names = [c.name for c in candidates]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"candidate names must be unique; repeated: {', '.join(dup)}")


def pick_videos(candidates: Sequence[Candidate], n: int, *, seed: int, purpose: str = "pick") -> Picks:
    """Pick ``n`` candidates by proportional stratified allocation, balanced across strata.

    Seats come from :func:`allocate_seats`. They are then filled one at a time: among the
    not yet picked members of strata with an open seat, the one whose group values
    (e.g. skill, then surgeon) were picked least often so far wins; ties go to the earlier
    place in its stratum's seeded round-robin order, then to the stratum's seeded tiebreak.
    So the left-out factors spread over the whole sample, not only inside each stratum.
    """
    _check_unique(candidates)
    if n > len(candidates):
        raise ValueError(f"asked for {n} videos but only {len(candidates)} are candidates")
    by_stratum: dict[str, list[Candidate]] = {}
    for c in candidates:
        by_stratum.setdefault(c.stratum, []).append(c)
    sizes = {k: len(v) for k, v in sorted(by_stratum.items())}
    seats = allocate_seats(sizes, n, rng=seeded_rng(seed, f"{purpose}:seats"))
    orders = {k: round_robin(by_stratum[k], rng=seeded_rng(seed, f"{purpose}:{k}")) for k in sorted(by_stratum)}
    rank = {c.name: i + 1 for order in orders.values() for i, c in enumerate(order)}
    tiebreak_rng = seeded_rng(seed, f"{purpose}:fill")
    tiebreak = {k: tiebreak_rng.random() for k in sorted(by_stratum)}
    open_seats = {k: v for k, v in seats.items() if v > 0}
    used: list[dict[str, int]] = []
    picked: list[str] = []
    taken: set[str] = set()
    while open_seats:
        def cost(c: Candidate) -> tuple:
            return (
                tuple(used[d].get(g, 0) if d < len(used) else 0 for d, g in enumerate(c.group)),
                rank[c.name], tiebreak[c.stratum],
            )

        best = min((c for k in open_seats for c in orders[k] if c.name not in taken), key=cost)
        picked.append(best.name)
        taken.add(best.name)
        for d, g in enumerate(best.group):
            while len(used) <= d:
                used.append({})
            used[d][g] = used[d].get(g, 0) + 1
        open_seats[best.stratum] -= 1
        if not open_seats[best.stratum]:
            del open_seats[best.stratum]
    return Picks(seats=seats, sizes=sizes, picked=picked, rank=rank)


def split_videos(picked: Sequence[Candidate], n_val: int, *, seed: int) -> dict[str, str]:
    """``name -> "train" | "val"`` with ``n_val`` validation videos, stratified."""
    if n_val > len(picked):
        raise ValueError(f"cannot put {n_val} of {len(picked)} picked videos in validation")
    val = set(pick_videos(picked, n_val, seed=seed, purpose="val").picked) if n_val else set()
    return {c.name: ("val" if c.name in val else "train") for c in sorted(picked, key=lambda c: c.name)}
