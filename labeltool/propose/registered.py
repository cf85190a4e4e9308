"""Proposers backed by a model registered in the store (``labeltool train``): lookup and checks.

``--model ID_OR_NAME`` is resolved here, once, before a run opens: the model must exist,
be of the proposer's kind, have intact weights (SHA-256 checked) and have been trained on
frames of the size of the videos it is asked to propose for. Every failure is one line
that names the fix, and nothing is written. YOLO weights are handed to ultralytics as a file:
a copy in the cache folder (``LABELTOOL_CACHE``, default ``~/.cache/labeltool``), named by
its SHA-256 and written atomically.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from labeltool.propose.base import VideoInfo
from labeltool.propose.hub import ProposerError
from labeltool.store.models_registry import ModelError, ModelInfo, get_model, model_weights


def load_registered(store: Any, ref: int | str, kind: str) -> tuple[ModelInfo, bytes]:
    """``(info, weights)`` of a registered model of ``kind``; one-line errors otherwise."""
    if store is None:
        raise ProposerError(f"--model needs the store the model is registered in (pass --db); "
                            f"the {kind} proposer was built without one")

    def read(session):
        info = get_model(session, ref, kind=kind)
        return info, model_weights(session, info.id)

    return store.read(read)


def model_entry(info: ModelInfo) -> dict[str, Any]:
    """``Run.model_ids`` entry of a registered model."""
    return {"id": f"model:{info.id}", "name": info.name, "revision": info.revision}


def check_frame_size(info: ModelInfo, videos: list[VideoInfo]) -> None:
    """Refuse videos whose stored frames are not the size the model was trained on."""
    wrong = [v for v in videos if tuple(v.size_wh) != tuple(info.size_wh)]
    if wrong:
        v = wrong[0]
        raise ProposerError(
            f"model {info.name!r} was trained on {info.size_wh[0]}x{info.size_wh[1]} frames but {v.name} is stored at "
            f"{v.size_wh[0]}x{v.size_wh[1]}; train a model on videos of that size "
            f"(labeltool train --kind {info.kind} --videos {v.name}) or leave the video out (--video)"
        )


def cache_dir() -> Path:
    return Path(os.environ.get("LABELTOOL_CACHE") or Path.home() / ".cache" / "labeltool").expanduser()


def weights_file(info: ModelInfo, blob: bytes, suffix: str = ".pt") -> Path:
    """A file holding ``blob`` (reused when a complete copy is already cached)."""
    folder = cache_dir() / "models"
    path = folder / f"{info.weights_sha256}{suffix}"
    if path.is_file() and path.stat().st_size == len(blob):
        return path
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".part")
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
        os.replace(tmp, path)
    except OSError as exc:
        raise ModelError(f"cannot write the weights of model {info.name!r} to {folder} ({exc.strerror}); "
                         "set LABELTOOL_CACHE to a writable folder") from None
    return path
