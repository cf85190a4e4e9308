"""Metric3D (v2) through ``torch.hub``, as in the paper.

``--depth metric3d --depth-model REPO_OR_DIR[:ENTRY]``:

- a local clone of https://github.com/YvanYin/Metric3D (``source="local"``), or
- the hub id ``yvanyin/metric3d`` (``source="github"``, needs internet),

with the hub entry point after a colon (default ``metric3d_vit_small``; also
``metric3d_vit_large``, ``metric3d_vit_giant2``, ``metric3d_convnext_large``; the paper
does not name its variant, only 142 M parameters). The entry points
download their weights on first use, so build the torch hub cache on a machine with
internet (``python -c "import torch; torch.hub.load('yvanyin/metric3d',
'metric3d_vit_small', pretrain=True)"``) and copy ``~/.cache/torch/hub`` over.

Pre- and post-processing follow the repository's hubconf example: keep-ratio resize into
the model's input size, pad with the mean colour, ImageNet mean/std in 0..255, predict in
the canonical camera (focal 1000 px), unpad, resize back, and de-canonicalise by
``fx * scale / 1000``. The cache holds the canonical map; the focal factor is applied when
it is read (:meth:`Metric3D.postscale`), so the output is metric exactly when the video's
intrinsics are known.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from labeltool.track3d.depth.base import DepthBackend, DepthError, FrameRef, check_map

DEFAULT_REPO = "yvanyin/metric3d"
DEFAULT_ENTRY = "metric3d_vit_small"
CANONICAL_FOCAL_PX = 1000.0
PAD_RGB = (123.675, 116.28, 103.53)
STD_RGB = (58.395, 57.12, 57.375)
_HUB_ID = re.compile(r"^[A-Za-z0-9_.-]+/[A-Za-z0-9_.-]+(:[A-Za-z0-9_.-]+)?$")


def input_size_for(entry: str) -> tuple[int, int]:
    """``(H, W)`` the model expects: ViT models 616x1064, ConvNeXt 544x1216."""
    return (616, 1064) if "vit" in entry else (544, 1216)


def resize_scale(size_wh: tuple[int, int], input_hw: tuple[int, int]) -> float:
    w, h = size_wh
    return min(input_hw[0] / h, input_hw[1] / w)


def preprocess(rgb: np.ndarray, input_hw: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """RGB uint8 ``(H, W, 3)`` → normalised ``(3, h_in, w_in)`` float32 and the padding
    ``(top, bottom, left, right)`` added after the keep-ratio resize."""
    import cv2

    h, w = rgb.shape[:2]
    s = resize_scale((w, h), input_hw)
    small = cv2.resize(rgb, (int(w * s), int(h * s)), interpolation=cv2.INTER_LINEAR)
    ph, pw = input_hw[0] - small.shape[0], input_hw[1] - small.shape[1]
    pad = (ph // 2, ph - ph // 2, pw // 2, pw - pw // 2)
    padded = cv2.copyMakeBorder(small, pad[0], pad[1], pad[2], pad[3], cv2.BORDER_CONSTANT, value=PAD_RGB)
    x = (padded.astype(np.float32) - np.float32(PAD_RGB)) / np.float32(STD_RGB)
    return np.ascontiguousarray(x.transpose(2, 0, 1)), pad


def postprocess(pred_hw: np.ndarray, pad: tuple[int, int, int, int], size_wh: tuple[int, int]) -> np.ndarray:
    """Unpad the canonical prediction and resize it (bilinear) to the frame size."""
    import cv2

    top, bottom, left, right = pad
    h_in, w_in = pred_hw.shape
    crop = np.asarray(pred_hw, dtype=np.float32)[top:h_in - bottom, left:w_in - right]
    return cv2.resize(crop, tuple(size_wh), interpolation=cv2.INTER_LINEAR)


def parse_model_ref(ref: str | None) -> tuple[str, str, str]:
    """``REPO_OR_DIR[:ENTRY]`` → ``(repo_or_dir, entry, source)``; checks a local dir exists."""
    ref = ref or DEFAULT_REPO
    repo, entry = ref, DEFAULT_ENTRY
    head, sep, tail = ref.rpartition(":")
    if sep and tail and "/" not in tail and not re.match(r"^[A-Za-z]$", head):
        repo, entry = head, tail
    path = Path(repo).expanduser()
    if path.exists() or not _HUB_ID.match(repo) or repo.startswith((".", "~")):
        if not (path / "hubconf.py").is_file():
            raise DepthError(
                f"Metric3D repo {repo} not found (no hubconf.py there); clone it on a machine with "
                "internet (git clone https://github.com/YvanYin/Metric3D) and pass its folder, or "
                f"pass the hub id {DEFAULT_REPO}"
            )
        return str(path.resolve()), entry, "local"
    return repo, entry, "github"


class Metric3D(DepthBackend):
    name = "metric3d"
    metric = True
    batch_size = 2

    def __init__(self, model: str | None = None, *, device: str | None = None, batch_size: int | None = None) -> None:
        self.repo, self.entry, self.source = parse_model_ref(model)
        self.input_hw = input_size_for(self.entry)
        self.cache_key = f"metric3d:{self.repo}:{self.entry}:canonical"
        self.description = f"Metric3D {self.entry} via torch.hub ({self.source}: {self.repo})"
        self.device = device
        if batch_size:
            self.batch_size = int(batch_size)
        self._net = None

    def _load(self) -> None:
        import torch

        try:
            net = torch.hub.load(self.repo, self.entry, pretrain=True, source=self.source, trust_repo=True)
        except Exception as exc:  # network, missing weights, bad entry: one clear line
            raise DepthError(
                f"cannot load Metric3D {self.entry} from {self.repo} ({type(exc).__name__}: {exc}); "
                "the weights download on first use, so load it once on a machine with internet"
            ) from None
        self.device = self.device or ("cuda" if torch.cuda.is_available() else "cpu")
        self._net = net.to(self.device).eval()

    def predict(self, frames: list[FrameRef], rgbs: list[np.ndarray | None]) -> list[np.ndarray]:
        import torch

        if self._net is None:
            self._load()
        batch, pads = zip(*(preprocess(rgb, self.input_hw) for rgb in rgbs))
        x = torch.from_numpy(np.stack(batch)).to(self.device)
        with torch.inference_mode():
            pred, _conf, _ = self._net.inference({"input": x})
        pred = pred.float().cpu().numpy()[:, 0]
        return [check_map(postprocess(p, pad, f.size_wh), f, self.name) for p, pad, f in zip(pred, pads, frames)]

    def postscale(self, frame: FrameRef) -> float:
        """Canonical → metric: ``fx * resize_scale / 1000`` (1.0 without intrinsics)."""
        if frame.intrinsics is None:
            return 1.0
        return frame.intrinsics.fx * resize_scale(frame.size_wh, self.input_hw) / CANONICAL_FOCAL_PX
