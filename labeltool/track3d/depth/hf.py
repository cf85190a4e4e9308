"""Depth Anything (V1/V2, relative or metric) and DPT models through transformers.

``--depth depth-anything --depth-model ID_OR_DIR`` loads ``AutoImageProcessor`` and
``AutoModelForDepthEstimation`` from a Hugging Face model id (needs the files in the local
cache, e.g. ``huggingface-cli download depth-anything/Depth-Anything-V2-Small-hf`` on a
machine with internet) or a local directory written by ``save_pretrained``. Weights load
on the first frame that is not already cached, so a fully cached evaluation never touches
the model.

Output: the model's ``predicted_depth`` resized (bicubic) to the frame. Relative models
(``depth_estimation_type`` ``relative``, and DPT) predict affine-invariant *inverse* depth
(larger = nearer); metric ones (``...-Metric-...-hf``) predict metres.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from labeltool.track3d.depth.base import DepthBackend, DepthError, FrameRef, check_map

DEFAULT_MODEL = "depth-anything/Depth-Anything-V2-Small-hf"


def _is_local(model: str) -> bool:
    return Path(model).expanduser().exists() or model.startswith((".", "/", "~")) or model.count("/") > 1


def _read_config(model: str) -> dict:
    """The model's config.json (local dir or HF cache), without loading weights."""
    if _is_local(model):
        path = Path(model).expanduser()
        cfg = path / "config.json"
        if not cfg.is_file():
            raise DepthError(
                f"--depth-model {model}: no config.json there; pass a folder written by "
                "save_pretrained() or a Hugging Face model id such as " + DEFAULT_MODEL
            )
        return json.loads(cfg.read_text(encoding="utf-8"))
    from huggingface_hub import hf_hub_download

    try:
        return json.loads(Path(hf_hub_download(model, "config.json")).read_text(encoding="utf-8"))
    except Exception as exc:  # offline, unknown id, no access: one clear message
        raise DepthError(
            f"cannot find depth model {model!r} ({type(exc).__name__}); download it on a machine "
            f"with internet (huggingface-cli download {model} --local-dir DIR) and pass "
            "--depth-model DIR"
        ) from None


class DepthAnything(DepthBackend):
    name = "depth-anything"
    batch_size = 4

    def __init__(self, model: str | None = None, *, device: str | None = None, batch_size: int | None = None) -> None:
        self.model_ref = model or DEFAULT_MODEL
        local = _is_local(self.model_ref)
        ref = str(Path(self.model_ref).expanduser().resolve()) if local else self.model_ref
        config = _read_config(self.model_ref)
        kind = config.get("depth_estimation_type", "relative")
        self.metric = kind == "metric"
        self.cache_key = f"depth-anything:{ref}"
        self.description = f"{config.get('model_type', 'depth model')} {kind} depth from {ref}"
        self.device = device
        if batch_size:
            self.batch_size = int(batch_size)
        self._processor = None
        self._net = None

    def _load(self) -> None:
        import torch
        from transformers import AutoImageProcessor, AutoModelForDepthEstimation

        try:
            self._processor = AutoImageProcessor.from_pretrained(self.model_ref)
            self._net = AutoModelForDepthEstimation.from_pretrained(self.model_ref)
        except (OSError, ValueError) as exc:
            raise DepthError(f"cannot load depth model {self.model_ref!r}: {exc}") from None
        self.device = self.device or ("cuda" if torch.cuda.is_available() else "cpu")
        self._net.to(self.device).eval()

    def predict(self, frames: list[FrameRef], rgbs: list[np.ndarray | None]) -> list[np.ndarray]:
        import torch

        if self._net is None:
            self._load()
        inputs = self._processor(images=list(rgbs), return_tensors="pt").to(self.device)
        with torch.inference_mode():
            outputs = self._net(**inputs)
        sizes = [(f.size_wh[1], f.size_wh[0]) for f in frames]
        post = self._processor.post_process_depth_estimation(outputs, target_sizes=sizes)
        return [
            check_map(p["predicted_depth"].float().cpu().numpy(), f, self.name) for p, f in zip(post, frames)
        ]
