"""Proposer models learned from the residents' corrections (``labeltool train``).

``train_model(store, TrainOptions(kind="learned" | "yolo", ...))`` reads the curated labels,
trains, scores on held-out curated frames and registers the model in the store's ``models``
table (:mod:`labeltool.store.models_registry`). The ``learned`` network, its features,
augmentation, training and inference live in ``net``, ``features``, ``augment``, ``train``
and ``predict``; the proposers that use registered models are ``labeltool.propose.learned``
and ``labeltool.propose.yolo``.
"""

from labeltool.learn.pipeline import TrainError, TrainOptions, TrainResult, train_model

__all__ = ["TrainError", "TrainOptions", "TrainResult", "train_model"]
