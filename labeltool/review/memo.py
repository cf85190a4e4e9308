"""The report's memo of mask IoUs: a label's figures change only when the label (or what it is
compared with) does.

The lead's report compares every human label with the proposal it started from (corrections,
effort) and every second annotation with the curated one (agreement): one RLE IoU per pair,
the costliest part of a cold report. A pair is named by what fixes both masks:

- ``(label id, label version, label updated_at)`` for a stored label: every save bumps the
  version (``store.labels.save_label``), and ``updated_at`` guards against a reused id;
- ``("r", revision id)`` or ``("p", proposal id)`` for a proposal: revisions and proposals
  are append-only, so the same id always holds the same mask.

:class:`IouMemo` keeps the IoU of each pair it was asked for. A long-lived process (the
dashboard) keeps one per store, so a second report computes only the pairs whose labels
changed; after each report the pairs it did not use are dropped (:meth:`IouMemo.keep_only`),
so the memo never holds more than one report's pairs. ``labeltool progress`` builds a fresh
one (a cold report).

It also keeps what the report reads of each proposal payload besides its mask (run, source,
model, tip: :meth:`IouMemo.proposal`), by proposal key: payloads never change either.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable, Iterable, Mapping

LabelKey = tuple[int, int, object]            # (label id, version, updated_at)
ProposalKey = tuple[str, int]                 # ("r", revision id) | ("p", proposal id)
PairKey = tuple[Hashable, Hashable]


class IouMemo:
    """``pair key -> IoU``, thread-safe; see the module docstring."""

    def __init__(self) -> None:
        self._ious: dict[PairKey, float] = {}
        self._proposals: dict[ProposalKey, dict] = {}
        self._lock = threading.Lock()
        self.computed = 0  # pairs computed over this memo's life (what a warm report saved shows here)

    def __len__(self) -> int:
        return len(self._ious)

    def missing(self, pairs: Iterable[PairKey]) -> list[PairKey]:
        """The pairs not known yet (each once, in first-seen order)."""
        with self._lock:
            return [p for p in dict.fromkeys(pairs) if p not in self._ious]

    def fill(self, pairs: Iterable[PairKey], iou_of: Callable[[PairKey], float]) -> None:
        """Compute ``iou_of(pair)`` for every pair not known yet and keep it."""
        todo = self.missing(pairs)
        found = {p: float(iou_of(p)) for p in todo}
        with self._lock:
            self._ious.update(found)
            self.computed += len(found)

    def get(self, pair: PairKey) -> float:
        with self._lock:
            return self._ious[pair]

    def keep_only(self, pairs: Iterable[PairKey], proposals: Iterable[ProposalKey] = ()) -> None:
        """Drop every pair and proposal but these (the ones the last report used)."""
        keep, keep_p = set(pairs), set(proposals)
        with self._lock:
            self._ious = {p: v for p, v in self._ious.items() if p in keep}
            self._proposals = {k: v for k, v in self._proposals.items() if k in keep_p}

    def proposals_missing(self, keys: Iterable[ProposalKey]) -> list[ProposalKey]:
        with self._lock:
            return [k for k in dict.fromkeys(keys) if k not in self._proposals]

    def put_proposals(self, found: Mapping[ProposalKey, dict]) -> None:
        with self._lock:
            self._proposals.update(found)

    def proposal(self, key: ProposalKey) -> dict:
        """What the report reads of a proposal payload besides its mask (see the module docstring)."""
        with self._lock:
            return self._proposals[key]

    def snapshot(self) -> Mapping[PairKey, float]:
        with self._lock:
            return dict(self._ious)
