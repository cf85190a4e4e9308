"""``florence-sam2``: the paper's zero-shot stage. Florence-2 boxes → SAM 2 masks → tips.

Per frame (image mode):

1. Florence-2 answers the text prompt with boxes; :func:`labeltool.propose.boxes.select_tool_boxes`
   keeps one tightest-fit box per tool (rules in that module). A tool without a box this
   frame reuses its previous box for up to ``max_box_gap`` frames (``box_source``
   ``"previous"``), then is missing.
2. SAM 2 segments each box (the image is encoded once for both tools).
3. **Lost masks are re-inferred**, as the paper describes: a mask is *lost* when it is
   empty, smaller than ``min_mask_px``, or jumps (IoU with the tool's previous mask below
   ``jump_iou``). Re-inference asks SAM 2 for its three candidates for the same box and
   keeps the one most consistent with the previous mask; if that is still lost and the
   box moved, the previous frame's box is tried. Flags: ``reinferred``, ``lost_reason``.
4. The tip comes from the mask by ``tip_rule`` (``front`` default, ``paper`` available).

Video mode (``video_mode=True``): Florence-2 runs only on keyframes (every
``keyframe_every`` frames, and on any frame whose tracked mask is lost); SAM 2's video
model is seeded with the keyframe boxes and propagates masks to the frames in between.

Score: SAM 2's predicted IoU of the chosen mask (image mode) or its presence score
(video mode), in [0, 1].
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from labeltool.masks import mask_iou
from labeltool.propose.base import FrameLabels, Frames, Proposer, ToolResult, batched
from labeltool.propose.boxes import BoxRules, box_iou, select_tool_boxes
from labeltool.propose.florence import DEFAULT_FLORENCE, DEFAULT_PROMPT, FlorenceDetector
from labeltool.propose.hub import ProposerError
from labeltool.propose.sam2_backend import DEFAULT_SAM2, Sam2Segmenter
from labeltool.propose.tips import DEFAULT_TIP_RULE, TIP_RULES, mask_to_tip_xy
from labeltool.record import TOOLS

OBJ_IDS = {"left": 1, "right": 2}
RUNTIME_OPTIONS = ("device", "batch_size")  # do not change the output: not part of the run identity


def lost_reason(mask: np.ndarray | None, previous: np.ndarray | None, *, min_px: int, jump_iou: float) -> str | None:
    """Why a mask counts as lost (``"empty"``, ``"tiny"``, ``"jump"``), or None."""
    if mask is None or not mask.any():
        return "empty"
    if int(np.count_nonzero(mask)) < min_px:
        return "tiny"
    if previous is not None and previous.any() and mask_iou(mask, previous) < jump_iou:
        return "jump"
    return None


class FlorenceSam2Proposer(Proposer):
    """Florence-2 + SAM 2 through transformers (image mode or SAM 2 video mode)."""

    name = "florence-sam2"
    version = 1

    def __init__(
        self,
        *,
        florence: str = DEFAULT_FLORENCE,
        sam2: str = DEFAULT_SAM2,
        prompt: str = DEFAULT_PROMPT,
        device: str = "auto",
        batch_size: int = 4,
        half: bool | None = None,
        video_mode: bool = False,
        keyframe_every: int = 8,
        num_beams: int = 3,
        max_new_tokens: int = 256,
        tip_rule: str = DEFAULT_TIP_RULE,
        min_mask_px: int = 150,
        jump_iou: float = 0.3,
        max_box_gap: int = 2,
        detector: FlorenceDetector | None = None,
        segmenter: Sam2Segmenter | None = None,
    ) -> None:
        if tip_rule not in TIP_RULES:
            raise ValueError(f"unknown tip rule {tip_rule!r}; choose one of {', '.join(TIP_RULES)}")
        if batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}")
        if keyframe_every < 1:
            raise ValueError(f"keyframe_every must be at least 1, got {keyframe_every}")
        if not prompt.strip():
            raise ValueError("the Florence-2 prompt is empty; pass --prompt 'surgical tools' or similar")
        super().__init__(
            florence=str(florence), sam2=str(sam2), prompt=prompt, device=device, batch_size=batch_size,
            half=half, video_mode=video_mode, keyframe_every=keyframe_every, num_beams=num_beams,
            max_new_tokens=max_new_tokens, tip_rule=tip_rule, min_mask_px=min_mask_px, jump_iou=jump_iou,
            max_box_gap=max_box_gap,
        )
        self.detector = detector
        self.segmenter = segmenter
        self.rules = BoxRules()

    @classmethod
    def build(cls, **options: Any) -> FlorenceSam2Proposer:
        """Load Florence-2 and SAM 2 (hub ids or local folders) onto the device."""
        self = cls(**options)
        o = self.options
        if self.detector is None:
            self.detector = FlorenceDetector.from_pretrained(
                o["florence"], o["device"], half=o["half"], num_beams=o["num_beams"], max_new_tokens=o["max_new_tokens"])
        if self.segmenter is None:
            self.segmenter = Sam2Segmenter.from_pretrained(o["sam2"], o["device"], half=o["half"])
        return self

    @property
    def model_ids(self) -> dict[str, Any]:
        out = {}
        if self.detector is not None:
            out["florence"] = self.detector.entry
        if self.segmenter is not None:
            out["sam2"] = self.segmenter.entry
        return out

    @property
    def prompt(self) -> str | None:
        return self.options["prompt"]

    @property
    def params(self) -> dict[str, Any]:
        return {"version": self.version, **{k: v for k, v in sorted(self.options.items())
                                            if k not in RUNTIME_OPTIONS and k not in ("florence", "sam2", "prompt")}}

    def reset_state(self, previous: FrameLabels | None) -> None:
        self._boxes: dict[str, tuple | None] = {t: None for t in TOOLS}
        self._box_age: dict[str, int] = {t: 0 for t in TOOLS}
        self._since_key = None  # frames since the last keyframe (video mode)
        for tool, rec in (previous or {}).items():
            if not rec.is_empty:
                self._boxes[tool] = rec.bbox_xyxy

    # -- shared steps ------------------------------------------------------------------
    def _choose_boxes(self, detections: list, size_wh: tuple[int, int]) -> dict[str, tuple[tuple | None, str]]:
        chosen = select_tool_boxes([d.xyxy for d in detections], size_wh, previous=self._boxes, rules=self.rules)
        out = {}
        for tool in TOOLS:
            box = chosen.boxes[tool]
            if box is not None:
                self._box_age[tool] = 0
                out[tool] = (box, "florence")
            elif self._boxes[tool] is not None and self._box_age[tool] < self.options["max_box_gap"]:
                self._box_age[tool] += 1
                out[tool] = (self._boxes[tool], "previous")
            else:
                out[tool] = (None, "none")
        return out

    def _result(self, tool: str, mask: np.ndarray | None, score: float, flags: dict) -> ToolResult:
        if mask is None or not mask.any():
            return ToolResult(mask=None, score=0.0, flags=flags)
        tip = mask_to_tip_xy(mask, tool, self.options["tip_rule"])
        return ToolResult(mask=mask, tip_xy=tip, score=float(np.clip(score, 0.0, 1.0)), flags=flags)

    def _remember(self, tool: str, box: tuple | None) -> None:
        self._boxes[tool] = box

    # -- image mode --------------------------------------------------------------------
    def _segment_box(self, tool: str, box: tuple, source: str) -> tuple[np.ndarray, float, dict]:
        seg = self.segmenter
        o = self.options
        prev_mask = self.previous(tool)[0]
        masks, scores = seg.predict_candidates(box_xyxy=box, multimask=False)
        mask, score = masks[0], float(scores[0])
        reason = lost_reason(mask, prev_mask, min_px=o["min_mask_px"], jump_iou=o["jump_iou"])
        flags: dict[str, Any] = {"box_xyxy": [round(v, 1) for v in box], "box_source": source,
                                 "reinferred": False, "lost_reason": reason}
        if reason is None:
            return mask, score, flags
        flags["reinferred"] = True
        cands, cscores = seg.predict_candidates(box_xyxy=box, multimask=True)
        order = sorted(range(len(cands)), key=lambda i: (
            mask_iou(cands[i], prev_mask) if prev_mask is not None and prev_mask.any() else 0.0, cscores[i]), reverse=True)
        for i in order:
            if lost_reason(cands[i], prev_mask, min_px=o["min_mask_px"], jump_iou=o["jump_iou"]) is None:
                flags["lost_reason"] = None
                return cands[i], float(cscores[i]), flags
        old_box = self._boxes[tool]
        if old_box is not None and box_iou(old_box, box) < 0.9:
            m2, s2 = seg.predict_candidates(box_xyxy=old_box, multimask=False)
            if lost_reason(m2[0], prev_mask, min_px=o["min_mask_px"], jump_iou=o["jump_iou"]) is None:
                flags.update(lost_reason=None, box_source="previous-reinferred", box_xyxy=[round(v, 1) for v in old_box])
                return m2[0], float(s2[0]), flags
        return mask, score, flags  # still lost: keep SAM's answer, flagged

    def _image_tools(self, batch: list[tuple[int, np.ndarray]]) -> list[dict[str, ToolResult]]:
        frames = [rgb for _, rgb in batch]
        detections = self.detector.detect(frames, self.options["prompt"])
        encoded = self.segmenter.embed(frames)
        out = []
        for (_index, rgb), dets, image in zip(batch, detections, encoded):
            h, w = rgb.shape[:2]
            boxes = self._choose_boxes(dets, (w, h))
            self.segmenter.use_image(image)
            results = {}
            for tool in TOOLS:
                box, source = boxes[tool]
                if box is None:
                    results[tool] = self._result(tool, None, 0.0, {"box_source": "none", "n_boxes": len(dets)})
                    self._remember(tool, None)
                    continue
                mask, score, flags = self._segment_box(tool, box, source)
                flags["n_boxes"] = len(dets)
                if flags["lost_reason"] in ("empty", "tiny"):
                    mask = None
                results[tool] = self._result(tool, mask, score, flags)
                self._remember(tool, box)
            out.append(results)
        return out

    # -- video mode --------------------------------------------------------------------
    def _video_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        o = self.options
        tracker = self.segmenter.tracker()
        h, w = rgb.shape[:2]
        key = self._since_key is None or self._since_key + 1 >= o["keyframe_every"]
        results: dict[str, ToolResult] = {}
        if not key:
            self._since_key += 1
            tracked = tracker.track(rgb)
            for tool in TOOLS:
                oid = OBJ_IDS[tool]
                if oid not in tracked:
                    continue
                mask, score = tracked[oid]
                reason = lost_reason(mask, self.previous(tool)[0], min_px=o["min_mask_px"], jump_iou=o["jump_iou"])
                if reason is not None:
                    key = True  # a lost tracked mask: re-infer from a fresh keyframe
                    break
                results[tool] = self._result(tool, mask, score, {"box_source": "tracked", "reinferred": False,
                                                                  "lost_reason": None, "keyframe": False})
            if not key:
                for tool in TOOLS:
                    results.setdefault(tool, self._result(tool, None, 0.0, {"box_source": "tracked", "keyframe": False}))
                    if results[tool].mask is not None:
                        ys, xs = np.nonzero(results[tool].mask)
                        self._remember(tool, (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)))
                return results
        reinferred = self._since_key is not None and self._since_key + 1 < o["keyframe_every"]
        self._since_key = 0
        dets = self.detector.detect([rgb], o["prompt"])[0]
        boxes = {t: b for t, (b, _) in self._choose_boxes(dets, (w, h)).items() if b is not None}
        seeded = tracker.start(rgb, boxes={OBJ_IDS[t]: b for t, b in boxes.items()}) if boxes else {}
        for tool in TOOLS:
            flags = {"box_source": "florence" if tool in boxes else "none", "keyframe": True,
                     "reinferred": reinferred, "n_boxes": len(dets), "lost_reason": None}
            mask, score = seeded.get(OBJ_IDS[tool], (None, 0.0))
            if tool in boxes:
                flags["box_xyxy"] = [round(v, 1) for v in boxes[tool]]
            results[tool] = self._result(tool, mask, score, flags)
            self._remember(tool, boxes.get(tool))
        return results

    # -- the proposer API --------------------------------------------------------------
    def _ready(self) -> None:
        if self.detector is None or self.segmenter is None:
            raise ProposerError("florence-sam2 was not built; use FlorenceSam2Proposer.build(...) or build_proposer(...)")
        if not hasattr(self, "_boxes"):
            self.reset_state(None)

    def propose_tools(self, index: int, rgb: np.ndarray) -> dict[str, ToolResult]:
        self._ready()
        if self.options["video_mode"]:
            return self._video_tools(index, rgb)
        return self._image_tools([(index, rgb)])[0]

    def propose(self, frames: Frames) -> Iterator[tuple[int, FrameLabels]]:
        """Frames in order; image mode runs Florence-2 and SAM 2 on ``batch_size`` at once."""
        self._ready()
        if self.options["video_mode"]:
            for index, rgb in frames:
                yield index, self.finish_frame(self._video_tools(index, rgb), rgb.shape[:2])
            return
        for batch in batched(frames, self.options["batch_size"]):
            for (index, rgb), results in zip(batch, self._image_tools(batch)):
                yield index, self.finish_frame(results, rgb.shape[:2])
