"""Proposers by name. Adding one = one module with a :class:`~labeltool.propose.base.Proposer`
subclass plus one line here (``"name": "module:Class"``, imported only when used)."""

from __future__ import annotations

import importlib

from labeltool.propose.base import Proposer
from labeltool.propose.hub import ProposerError

PROPOSERS: dict[str, str] = {
    "classical": "labeltool.propose.classical:ClassicalProposer",
    "florence-sam2": "labeltool.propose.florence_sam2:FlorenceSam2Proposer",
    "yolo": "labeltool.propose.yolo:YoloProposer",
    "learned": "labeltool.propose.learned:LearnedProposer",
}
DEFAULT_PROPOSER = "classical"


def proposer_class(name: str) -> type[Proposer]:
    try:
        target = PROPOSERS[name]
    except KeyError:
        raise ProposerError(f"unknown proposer {name!r}; choose one of {', '.join(PROPOSERS)}") from None
    module, _, cls = target.partition(":")
    return getattr(importlib.import_module(module), cls)


def build_proposer(name: str, **options) -> Proposer:
    """Look up ``name`` and build it with ``options`` (loads models, may be slow)."""
    cls = proposer_class(name)
    try:
        return cls.build(**options)
    except TypeError as exc:
        if "unexpected keyword" not in str(exc):
            raise
        raise ProposerError(f"proposer {name!r} does not take these options: {exc}") from None
    except ValueError as exc:
        raise ProposerError(f"proposer {name!r}: {exc}") from None
