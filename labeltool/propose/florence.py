"""Florence-2 open-vocabulary boxes through transformers (``Florence2ForConditionalGeneration``).

:class:`FlorenceDetector` turns a batch of RGB frames and a text prompt into boxes
(``xyxy`` pixels of each frame). The prompt goes through Florence-2's
``<OPEN_VOCABULARY_DETECTION>`` task by default; a prompt that already starts with a task
token (``<OD>``, ``<CAPTION_TO_PHRASE_GROUNDING>`` ...) is used as written.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from labeltool.propose.hub import load_pretrained, model_entry, resolve_device, resolve_dtype

DEFAULT_FLORENCE = "florence-community/Florence-2-base"
FLORENCE_OPTION = "--florence"
DEFAULT_PROMPT = "surgical tools"
DEFAULT_TASK = "<OPEN_VOCABULARY_DETECTION>"


@dataclass(frozen=True)
class Detection:
    """One Florence-2 box in frame pixels."""

    xyxy: tuple[float, float, float, float]
    label: str


def split_task(prompt: str) -> tuple[str, str]:
    """``"<OD>"`` → (``"<OD>"``, ``""``); ``"surgical tools"`` → (open-vocabulary task, prompt)."""
    text = prompt.strip()
    if text.startswith("<") and ">" in text:
        task = text[: text.index(">") + 1]
        return task, text[len(task):].strip()
    return DEFAULT_TASK, text


def parsed_to_detections(parsed: dict[str, Any], size_wh: tuple[int, int]) -> list[Detection]:
    """Florence-2 ``post_process_generation`` output → detections clipped to the frame."""
    w, h = size_wh
    boxes = parsed.get("bboxes") or []
    labels = parsed.get("bboxes_labels") or parsed.get("labels") or [""] * len(boxes)
    out = []
    for box, label in zip(boxes, labels):
        x0, y0, x1, y1 = (float(v) for v in box)
        x0, x1 = sorted((min(max(x0, 0.0), w), min(max(x1, 0.0), w)))
        y0, y1 = sorted((min(max(y0, 0.0), h), min(max(y1, 0.0), h)))
        if x1 - x0 >= 1.0 and y1 - y0 >= 1.0:
            out.append(Detection(xyxy=(x0, y0, x1, y1), label=str(label)))
    return out


class FlorenceDetector:
    """Text-prompted boxes from Florence-2 for batches of frames."""

    def __init__(self, model: Any, processor: Any, *, device: str, dtype: Any, entry: dict,
                 num_beams: int = 3, max_new_tokens: int = 256) -> None:
        self.model = model
        self.processor = processor
        self.device = device
        self.dtype = dtype
        self.entry = entry
        self.num_beams = num_beams
        self.max_new_tokens = max_new_tokens

    @classmethod
    def from_pretrained(
        cls, model_id_or_dir: str = DEFAULT_FLORENCE, device: str = "auto", *, half: bool | None = None,
        num_beams: int = 3, max_new_tokens: int = 256,
    ) -> FlorenceDetector:
        from transformers import Florence2ForConditionalGeneration, Florence2Processor

        dev = resolve_device(device)
        dtype = resolve_dtype(dev, half, prefer="float16")
        model = load_pretrained(
            Florence2ForConditionalGeneration.from_pretrained, model_id_or_dir, option=FLORENCE_OPTION, dtype=dtype
        )
        processor = load_pretrained(
            Florence2Processor.from_pretrained, model_id_or_dir, option=FLORENCE_OPTION, need_config=False
        )
        # The decoder cannot run past its position table (tiny test models have a short one).
        limit = int(getattr(model.config.text_config, "max_position_embeddings", max_new_tokens + 2)) - 2
        return cls(model.to(dev).eval(), processor, device=dev, dtype=dtype, entry=model_entry(model_id_or_dir, model),
                   num_beams=num_beams, max_new_tokens=max(1, min(max_new_tokens, limit)))

    def detect(self, frames_rgb: Sequence[np.ndarray], prompt: str = DEFAULT_PROMPT) -> list[list[Detection]]:
        """Boxes for each frame of the batch (all frames share one prompt)."""
        import torch

        frames = list(frames_rgb)
        if not frames:
            return []
        task, text = split_task(prompt)
        inputs = self.processor(text=[task + text] * len(frames), images=frames, return_tensors="pt", padding=True)
        inputs = {k: v.to(self.device) for k, v in inputs.items()}
        inputs["pixel_values"] = inputs["pixel_values"].to(self.dtype)
        with torch.inference_mode():
            generated = self.model.generate(
                **inputs, max_new_tokens=self.max_new_tokens, num_beams=self.num_beams, do_sample=False,
            )
        texts = self.processor.batch_decode(generated, skip_special_tokens=False)
        out = []
        for frame, txt in zip(frames, texts):
            size_wh = (frame.shape[1], frame.shape[0])
            parsed = self.processor.post_process_generation(txt, task=task, image_size=size_wh)[task]
            out.append(parsed_to_detections(parsed if isinstance(parsed, dict) else {}, size_wh))
        return out
