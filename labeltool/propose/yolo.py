"""``yolo``: a YOLO-seg model trained on our exports, fed back as a proposer (ultralytics).

The model's classes are mapped to tools by name (a name containing ``left`` / ``right``,
as the YOLO export writes ``left_tool`` / ``right_tool``), else by index (0 = left,
1 = right). Per frame and tool the most confident instance above ``conf`` is kept; its
mask is the label, its confidence the score, the tip comes from ``tip_rule``.

ultralytics is an optional extra (``pip install 'labeltool[yolo]'``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from labeltool.propose.base import FrameLabels, Frames, Proposer, ToolResult, batched
from labeltool.propose.hub import ProposerError, resolve_device
from labeltool.propose.tips import DEFAULT_TIP_RULE, TIP_RULES, mask_to_tip_xy
from labeltool.record import TOOLS


def class_to_tool(names: dict[int, str]) -> dict[int, str]:
    """Model class index → tool, by name when the names say left/right, else 0/1."""
    out = {}
    for idx, name in names.items():
        low = str(name).lower()
        if "left" in low:
            out[int(idx)] = "left"
        elif "right" in low:
            out[int(idx)] = "right"
    if set(out.values()) != set(TOOLS):
        out = {0: "left", 1: "right"}
    return out


def file_revision(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return "sha256:" + h.hexdigest()[:16]


class YoloProposer(Proposer):
    name = "yolo"
    version = 1

    def __init__(self, *, weights: str | None = None, model: int | str | None = None, store: Any = None,
                 device: str = "auto", conf: float = 0.25, iou: float = 0.5, imgsz: int | None = None,
                 batch_size: int = 8, tip_rule: str = DEFAULT_TIP_RULE) -> None:
        if weights is None and model is None:
            raise ValueError("the yolo proposer needs --model ID_OR_NAME of a model registered by `labeltool train "
                             "--kind yolo`, or --weights PATH to a YOLO-seg .pt trained on a labeltool export")
        if weights is not None and model is not None:
            raise ValueError("pass either --model (a registered model) or --weights (a .pt file), not both")
        if tip_rule not in TIP_RULES:
            raise ValueError(f"unknown tip rule {tip_rule!r}; choose one of {', '.join(TIP_RULES)}")
        if not 0.0 <= conf <= 1.0:
            raise ValueError(f"conf must lie in [0, 1], got {conf}")
        where = {"model": str(model)} if model is not None else {"weights": str(Path(weights).expanduser().resolve())}
        super().__init__(**where, device=device, conf=conf, iou=iou, imgsz=imgsz, batch_size=batch_size,
                         tip_rule=tip_rule)
        self.store = store
        self.model = None
        self.registered = None  # ModelInfo of a registered model
        self._revision: str | None = None

    @classmethod
    def build(cls, **options: Any) -> YoloProposer:
        self = cls(**options)
        if "model" in self.options:
            from labeltool.propose.registered import load_registered, weights_file

            self.registered, blob = load_registered(self.store, self.options["model"], "yolo")
            path = weights_file(self.registered, blob)
            if self.options["imgsz"] is None:
                self.options["imgsz"] = int(self.registered.params.get("imgsz", 640))
        else:
            path = Path(self.options["weights"])
            if not path.is_file():
                raise ProposerError(f"YOLO weights {path} not found; pass --weights PATH to a trained YOLO-seg .pt")
        if self.options["imgsz"] is None:
            self.options["imgsz"] = 640
        try:
            from ultralytics import YOLO
        except ImportError:
            raise ProposerError("the yolo proposer needs ultralytics: pip install 'labeltool[yolo]'") from None
        try:
            self.model = YOLO(str(path), task="segment")
        except Exception as exc:
            why = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
            raise ProposerError(f"cannot load YOLO weights {path} ({why}); the file is corrupt or not a YOLO model: "
                                "train it again (labeltool train --kind yolo)") from None
        if getattr(self.model, "task", "segment") != "segment":
            raise ProposerError(f"{path} is a {self.model.task} model; the yolo proposer needs a segmentation (-seg) model")
        self._device = resolve_device(self.options["device"])
        self._revision = file_revision(path)
        self._classes = class_to_tool(dict(self.model.names))
        return self

    @property
    def model_ids(self) -> dict[str, Any]:
        if self.registered is not None:
            from labeltool.propose.registered import model_entry

            return {"yolo": model_entry(self.registered)}
        return {"yolo": {"id": self.options["weights"], "revision": self._revision}}

    def check_videos(self, videos: list) -> None:
        if self.registered is not None:
            from labeltool.propose.registered import check_frame_size

            check_frame_size(self.registered, videos)

    @property
    def params(self) -> dict[str, Any]:
        out = {"version": self.version, **{k: v for k, v in sorted(self.options.items())
                                           if k not in ("device", "batch_size", "weights", "model")}}
        if self.registered is not None:
            out["model_id"] = self.registered.id
        return out

    def predict_frames(self, frames: list[np.ndarray]) -> list[dict[str, ToolResult]]:
        """Raw per-tool results of a list of RGB frames (no temporal flags)."""
        import cv2

        o = self.options
        bgr = [np.ascontiguousarray(f[..., ::-1]) for f in frames]  # ultralytics reads arrays as BGR
        results = self.model.predict(bgr, conf=o["conf"], iou=o["iou"], imgsz=o["imgsz"], device=self._device,
                                     verbose=False, retina_masks=True)
        out = []
        for frame, res in zip(frames, results):
            h, w = frame.shape[:2]
            tools: dict[str, ToolResult] = {}
            if res.masks is not None and res.boxes is not None and len(res.boxes):
                cls = res.boxes.cls.cpu().numpy().astype(int)
                confs = res.boxes.conf.cpu().numpy()
                data = res.masks.data.cpu().numpy()
                for i in np.argsort(-confs):
                    tool = self._classes.get(int(cls[i]))
                    if tool is None or tool in tools:
                        continue
                    m = data[i] > 0.5
                    if m.shape != (h, w):
                        m = cv2.resize(m.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
                    if m.any():
                        flags = {"yolo_class": int(cls[i])}
                        if self.registered is not None:
                            flags["model_id"] = self.registered.id
                        tools[tool] = ToolResult(mask=m, tip_xy=mask_to_tip_xy(m, tool, o["tip_rule"]),
                                                 score=float(confs[i]), flags=flags)
            out.append(tools)
        return out

    def _ready(self) -> None:
        if self.model is None:
            raise ProposerError("the yolo proposer was not built; use YoloProposer.build(weights=... or model=...)")

    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        self._ready()
        return self.predict_frames([rgb])[0]

    def propose(self, frames: Frames) -> Iterator[tuple[int, FrameLabels]]:
        """Frames in order, predicted ``batch_size`` at a time."""
        self._ready()
        for batch in batched(frames, self.options["batch_size"]):
            for (index, rgb), tools in zip(batch, self.predict_frames([f for _, f in batch])):
                yield index, self.finish_frame(tools, rgb.shape[:2])
