"""``learned``: a segmenter trained on the residents' corrections (``labeltool train --kind learned``).

Built from a model registered in the store (``--model ID_OR_NAME``). Per frame the network
gives background / left / right probabilities; masks, tips and scores follow
:mod:`labeltool.learn.predict`. When the model reads the background channel, each video's
temporal-median background is computed from its stored frames once, at the start of the
video. Every label records the model in its provenance: the run's ``model_ids`` hold the
model id, name and weights hash, and each proposal's flags hold ``model_id``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from labeltool.propose.base import Proposer, ToolResult, VideoInfo
from labeltool.propose.hub import ProposerError
from labeltool.propose.registered import check_frame_size, load_registered, model_entry
from labeltool.propose.tips import DEFAULT_TIP_RULE, TIP_RULES


class LearnedProposer(Proposer):
    name = "learned"
    version = 1

    def __init__(self, *, model: int | str | None = None, store: Any = None, tip_rule: str = DEFAULT_TIP_RULE,
                 threads: int | None = None) -> None:
        if model is None:
            raise ValueError("the learned proposer needs --model ID_OR_NAME of a model registered by "
                             "`labeltool train --kind learned` (`labeltool models list` shows them)")
        if tip_rule not in TIP_RULES:
            raise ValueError(f"unknown tip rule {tip_rule!r}; choose one of {', '.join(TIP_RULES)}")
        super().__init__(model=str(model), tip_rule=tip_rule)
        self.store = store
        self.threads = threads
        self.info = None
        self.segmenter = None
        self._background: np.ndarray | None = None

    @classmethod
    def build(cls, **options: Any) -> LearnedProposer:
        from labeltool.learn.checkpoint import load_segmenter

        self = cls(**options)
        self.info, blob = load_registered(self.store, self.options["model"], "learned")
        self.segmenter = load_segmenter(blob, name=f"{self.info.name!r} (id {self.info.id})",
                                        tip_rule=self.options["tip_rule"])
        if self.threads:
            import torch

            torch.set_num_threads(self.threads)
        return self

    @property
    def model_ids(self) -> dict[str, Any]:
        return {"learned": model_entry(self.info)} if self.info else {}

    @property
    def params(self) -> dict[str, Any]:
        return {"version": self.version, "model_id": self.info.id if self.info else None,
                "tip_rule": self.options["tip_rule"]}

    def check_videos(self, videos: list[VideoInfo]) -> None:
        check_frame_size(self._built(), videos)

    def _built(self):
        if self.info is None or self.segmenter is None:
            raise ProposerError("the learned proposer was not built; use LearnedProposer.build(model=..., store=...)")
        return self.info

    def reset_state(self, previous: dict | None) -> None:
        self._background = None
        if self.segmenter is not None and self.segmenter.background and self.video is not None:
            from labeltool.learn.learned import video_backgrounds
            from labeltool.learn.service import VideoFacts

            v = self.video
            facts = VideoFacts(v.video_id, v.name, v.size_wh, v.frame_count, None)
            self._background = video_backgrounds(self.store, [facts], self.segmenter.work_wh)[v.name]

    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        info = self._built()
        pred = self.segmenter.predict(rgb, self._background)
        return {tool: ToolResult(mask=p.mask, tip_xy=p.tip_xy, score=p.score, flags={"model_id": info.id})
                for tool, p in pred.items()}
