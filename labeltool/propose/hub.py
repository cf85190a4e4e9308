"""Model ids, local directories, devices and dtypes for the weight-based proposers.

Every model argument is a Hugging Face hub id (``facebook/sam2.1-hiera-tiny``) or a local
directory written by ``save_pretrained``. :func:`load_pretrained` is the one place that calls
``from_pretrained``: it turns "not downloaded and offline" into a one-line
:class:`MissingWeightsError` that names the model id and the option to point at a folder.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from labeltool.store import StoreError

T = TypeVar("T")

DEVICES = ("auto", "cpu", "cuda")
WEIGHT_FILES = ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin", "pytorch_model.bin.index.json")


class ProposerError(StoreError):
    """A proposer cannot be built or run as asked; the message names the fix."""


class MissingWeightsError(ProposerError):
    """Model weights are neither in a local folder nor downloadable."""


def hub_offline() -> bool:
    return any(os.environ.get(k, "").lower() in ("1", "true", "yes", "on") for k in ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE"))


def resolve_device(device: str = "auto") -> str:
    """``auto`` → ``cuda`` when a GPU is visible, else ``cpu``; ``cuda`` without one is an error."""
    import torch

    if device not in DEVICES and not device.startswith("cuda:"):
        raise ProposerError(f"--device must be one of {', '.join(DEVICES)}, got {device!r}")
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ProposerError("--device cuda was asked for but no CUDA GPU is visible; use --device cpu or auto")
    return device


def resolve_dtype(device: str, half: bool | None, *, prefer: str = "float16"):  # torch.dtype
    """float32 on CPU; on CUDA ``prefer`` (float16 / bfloat16) unless ``half`` is False."""
    import torch

    if device.startswith("cuda") and half is not False:
        return getattr(torch, prefer)
    if half and not device.startswith("cuda"):
        raise ProposerError("half precision needs --device cuda; drop --half on CPU")
    return torch.float32


def is_local(model: str | Path) -> bool:
    p = Path(model).expanduser()
    return p.is_absolute() or str(model).startswith((".", "~")) or p.exists()


def _check_local_dir(path: Path, *, option: str, need_config: bool) -> None:
    if not path.is_dir():
        raise MissingWeightsError(
            f"model folder {path} does not exist; pass an existing save_pretrained folder with {option} PATH"
        )
    if need_config and not (path / "config.json").is_file():
        raise MissingWeightsError(
            f"{path} is not a saved model (no config.json); point {option} at a folder written by save_pretrained"
        )


def missing_weights_message(model_id: str, option: str, cause: BaseException | None = None) -> str:
    why = "HF_HUB_OFFLINE is set" if hub_offline() else "the Hugging Face hub could not be reached"
    return (
        f"weights for {model_id!r} are not available ({why} and they are not in the local cache); "
        f"download them once with `huggingface-cli download {model_id}` or point {option} at a local "
        "folder written by save_pretrained"
    )


def load_pretrained(
    loader: Callable[..., T], model: str | Path, *, option: str, need_config: bool = True, **kwargs: Any
) -> T:
    """``loader(model, **kwargs)`` with missing-weights errors turned into one clear line.

    ``loader`` is a ``from_pretrained`` classmethod; ``need_config`` is False for processors.
    """
    name = str(model)
    if is_local(model):
        path = Path(model).expanduser().resolve()
        _check_local_dir(path, option=option, need_config=need_config)
        name = str(path)
    try:
        return loader(name, **kwargs)
    except OSError as exc:  # huggingface_hub's offline/not-found errors are OSError subclasses
        if is_local(model):
            raise MissingWeightsError(f"cannot load the model in {name}: {exc}".splitlines()[0]) from None
        raise MissingWeightsError(missing_weights_message(name, option, exc)) from None


def model_revision(model: str | Path, loaded: Any = None) -> str | None:
    """The hub commit of a downloaded model, or ``local:<hash of config.json>`` for a folder."""
    commit = getattr(getattr(loaded, "config", None), "_commit_hash", None)
    if commit:
        return str(commit)
    if is_local(model):
        cfg = Path(model).expanduser() / "config.json"
        if cfg.is_file():
            return "local:" + hashlib.sha256(cfg.read_bytes()).hexdigest()[:12]
    return None


def model_entry(model: str | Path, loaded: Any = None) -> dict[str, Any]:
    """``{"id": ..., "revision": ...}`` for ``Run.model_ids``."""
    name = str(Path(model).expanduser().resolve()) if is_local(model) else str(model)
    return {"id": name, "revision": model_revision(model, loaded)}


def config_summary(path: Path) -> dict[str, Any]:
    """The ``model_type`` and architectures of a saved model folder (for error messages)."""
    try:
        cfg = json.loads((path / "config.json").read_text())
    except (OSError, ValueError):
        return {}
    return {"model_type": cfg.get("model_type"), "architectures": cfg.get("architectures")}
