"""Proposers: machine labels for every frame, recorded as resumable runs in the store.

``build_proposer(name, **options)`` looks a proposer up in :data:`PROPOSERS` and builds it;
``run_proposer(store, proposer, videos=...)`` runs it into the store. Tip rules live in
:mod:`labeltool.propose.tips`, the SAM 2 wrapper the UI uses in
:mod:`labeltool.propose.sam2_backend`. Heavy dependencies (transformers, ultralytics) are
imported only when a proposer that needs them is built.
"""

from labeltool.propose.base import Proposer, ToolResult, VideoInfo
from labeltool.propose.hub import MissingWeightsError, ProposerError
from labeltool.propose.registry import DEFAULT_PROPOSER, PROPOSERS, build_proposer, proposer_class
from labeltool.propose.runner import RunSummary, run_proposer
from labeltool.propose.tips import DEFAULT_TIP_RULE, TIP_RULES, mask_to_tip_xy

__all__ = [
    "DEFAULT_PROPOSER", "DEFAULT_TIP_RULE", "PROPOSERS", "TIP_RULES", "MissingWeightsError", "Proposer",
    "ProposerError", "RunSummary", "ToolResult", "VideoInfo", "build_proposer", "mask_to_tip_xy",
    "proposer_class", "run_proposer",
]
