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

    def __init__(self, *, weights: str | None = None, device: str = "auto", conf: float = 0.25, iou: float = 0.5,
                 imgsz: int = 640, batch_size: int = 8, tip_rule: str = DEFAULT_TIP_RULE, model: Any = None) -> None:
        if weights is None:
            raise ValueError("the yolo proposer needs --weights PATH to a YOLO-seg .pt trained on a labeltool export")
        if tip_rule not in TIP_RULES:
            raise ValueError(f"unknown tip rule {tip_rule!r}; choose one of {', '.join(TIP_RULES)}")
        if not 0.0 <= conf <= 1.0:
            raise ValueError(f"conf must lie in [0, 1], got {conf}")
        super().__init__(weights=str(Path(weights).expanduser().resolve()), device=device, conf=conf, iou=iou,
                         imgsz=imgsz, batch_size=batch_size, tip_rule=tip_rule)
        self.model = model
        self._revision: str | None = None

    @classmethod
    def build(cls, **options: Any) -> YoloProposer:
        self = cls(**options)
        path = Path(self.options["weights"])
        if not path.is_file():
            raise ProposerError(f"YOLO weights {path} not found; pass --weights PATH to a trained YOLO-seg .pt")
        try:
            from ultralytics import YOLO
        except ImportError:
            raise ProposerError("the yolo proposer needs ultralytics: pip install 'labeltool[yolo]'") from None
        self.model = YOLO(str(path), task="segment")
        if getattr(self.model, "task", "segment") != "segment":
            raise ProposerError(f"{path} is a {self.model.task} model; the yolo proposer needs a segmentation (-seg) model")
        self._device = resolve_device(self.options["device"])
        self._revision = file_revision(path)
        self._classes = class_to_tool(dict(self.model.names))
        return self

    @property
    def model_ids(self) -> dict[str, Any]:
        return {"yolo": {"id": self.options["weights"], "revision": self._revision}}

    @property
    def params(self) -> dict[str, Any]:
        return {"version": self.version, **{k: v for k, v in sorted(self.options.items())
                                            if k not in ("device", "batch_size", "weights")}}

    def _predict(self, frames: list[np.ndarray]) -> list[dict[str, ToolResult]]:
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
                        tools[tool] = ToolResult(mask=m, tip_xy=mask_to_tip_xy(m, tool, o["tip_rule"]),
                                                 score=float(confs[i]), flags={"yolo_class": int(cls[i])})
            out.append(tools)
        return out

    def _ready(self) -> None:
        if self.model is None:
            raise ProposerError("the yolo proposer was not built; use YoloProposer.build(weights=...)")

    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        self._ready()
        return self._predict([rgb])[0]

    def propose(self, frames: Frames) -> Iterator[tuple[int, FrameLabels]]:
        """Frames in order, predicted ``batch_size`` at a time."""
        self._ready()
        for batch in batched(frames, self.options["batch_size"]):
            for (index, rgb), tools in zip(batch, self._predict([f for _, f in batch])):
                yield index, self.finish_frame(tools, rgb.shape[:2])
