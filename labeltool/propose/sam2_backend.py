"""SAM 2 through transformers: one image segmenter and a streaming video tracker.

The image side follows the SAM 2 predictor: :meth:`Sam2Segmenter.set_image` runs the image
encoder once (expensive), :meth:`Sam2Segmenter.predict` decodes a mask from a box and/or
points against the stored embedding (cheap) and returns a plain ``(H, W)`` bool array at
the image's own size. The UI calls exactly these three methods for click-to-refine.

The video side (:class:`Sam2VideoTracker`) wraps ``Sam2VideoModel`` in streaming mode:
``start`` seeds objects with boxes or masks on one frame, ``track`` segments each next frame
from the memory of the previous ones. :meth:`Sam2Segmenter.propagate` is the one-object
convenience built on it.

Model folders: a hub id (default :data:`DEFAULT_SAM2`) or a ``save_pretrained`` folder; the
public SAM 2.1 checkpoints hold the video model, which also loads as the image model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from labeltool.propose.hub import ProposerError, load_pretrained, model_entry, resolve_device, resolve_dtype

DEFAULT_SAM2 = "facebook/sam2.1-hiera-tiny"
SAM2_OPTION = "--sam2"


def _check_rgb(rgb: np.ndarray) -> np.ndarray:
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        shape = getattr(rgb, "shape", None)
        raise ValueError(f"image must be an (H, W, 3) uint8 RGB array, got {shape} {getattr(rgb, 'dtype', type(rgb))}")
    return rgb


@dataclass
class Sam2Image:
    """The encoder output for one image: what ``predict`` decodes against."""

    embeddings: list[Any]  # per-level tensors with a batch dimension of 1
    original_size_hw: tuple[int, int]


class Sam2Segmenter:
    """Box/point-prompted SAM 2 masks for single images (plus video propagation)."""

    def __init__(self, model: Any, processor: Any, *, device: str, dtype: Any, model_id: str, entry: dict) -> None:
        self.model = model
        self.processor = processor
        self.device = device
        self.dtype = dtype
        self.model_id = model_id
        self.entry = entry
        self._image: Sam2Image | None = None
        self._tracker: Sam2VideoTracker | None = None

    @classmethod
    def from_pretrained(
        cls, model_id_or_dir: str = DEFAULT_SAM2, device: str = "auto", *, half: bool | None = None
    ) -> Sam2Segmenter:
        """Load ``Sam2Model`` + ``Sam2Processor`` from a hub id or a local folder."""
        from transformers import Sam2Model, Sam2Processor
        from transformers.utils import logging as hf_logging

        dev = resolve_device(device)
        dtype = resolve_dtype(dev, half, prefer="bfloat16")
        verbosity = hf_logging.get_verbosity()
        hf_logging.set_verbosity_error()  # "sam2_video checkpoint into Sam2Model" is expected
        try:
            model = load_pretrained(Sam2Model.from_pretrained, model_id_or_dir, option=SAM2_OPTION, dtype=dtype)
            processor = load_pretrained(Sam2Processor.from_pretrained, model_id_or_dir, option=SAM2_OPTION, need_config=False)
        finally:
            hf_logging.set_verbosity(verbosity)
        model = model.to(dev).eval()
        return cls(model, processor, device=dev, dtype=dtype, model_id=str(model_id_or_dir),
                   entry=model_entry(model_id_or_dir, model))

    # -- images ---------------------------------------------------------------------------
    def embed(self, images_rgb: Sequence[np.ndarray]) -> list[Sam2Image]:
        """Run the image encoder on a batch of ``(H, W, 3)`` uint8 RGB images."""
        import torch

        images = [_check_rgb(im) for im in images_rgb]
        if not images:
            return []
        inputs = self.processor(images=images, return_tensors="pt")
        pixels = inputs["pixel_values"].to(self.device, self.dtype)
        with torch.inference_mode():
            levels = self.model.get_image_embeddings(pixels)
        sizes = inputs["original_sizes"].tolist()
        return [
            Sam2Image(embeddings=[lv[i:i + 1] for lv in levels], original_size_hw=(int(sizes[i][0]), int(sizes[i][1])))
            for i in range(len(images))
        ]

    def set_image(self, rgb: np.ndarray) -> None:
        """Encode one image (expensive); later :meth:`predict` calls reuse it."""
        self._image = self.embed([rgb])[0]

    def use_image(self, image: Sam2Image) -> None:
        """Make an already encoded image (from :meth:`embed`) the current one."""
        self._image = image

    def predict(
        self,
        box_xyxy: Sequence[float] | None = None,
        points_xy: Sequence[Sequence[float]] | None = None,
        point_labels: Sequence[int] | None = None,
    ) -> np.ndarray:
        """The best ``(H, W)`` bool mask for a box and/or points (labels 1 = on, 0 = off)."""
        masks, scores = self.predict_candidates(box_xyxy, points_xy, point_labels)
        return masks[int(np.argmax(scores))]

    def predict_candidates(
        self,
        box_xyxy: Sequence[float] | None = None,
        points_xy: Sequence[Sequence[float]] | None = None,
        point_labels: Sequence[int] | None = None,
        *,
        multimask: bool | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(K, H, W)`` bool masks and their ``(K,)`` predicted IoUs for one prompt.

        ``multimask`` defaults to SAM's rule: three candidates for a single point, one mask
        for a box or several points.
        """
        import torch

        if self._image is None:
            raise ProposerError("An image must be set with .set_image(...) before mask prediction.")
        if box_xyxy is None and not points_xy:
            raise ValueError("give box_xyxy and/or points_xy to predict a mask")
        if points_xy and point_labels is not None and len(point_labels) != len(points_xy):
            raise ValueError(f"{len(points_xy)} points but {len(point_labels)} point_labels; give one label per point")
        image = self._image
        kwargs: dict[str, Any] = {}
        if box_xyxy is not None:
            kwargs["input_boxes"] = [[[float(v) for v in box_xyxy]]]
        if points_xy:
            kwargs["input_points"] = [[[[float(x), float(y)] for x, y in points_xy]]]
            labels = point_labels if point_labels is not None else [1] * len(points_xy)
            kwargs["input_labels"] = [[[int(v) for v in labels]]]
        if multimask is None:
            multimask = box_xyxy is None and len(points_xy or []) == 1
        enc = self.processor(original_sizes=[list(image.original_size_hw)], return_tensors="pt", **kwargs)
        feed = {k: enc[k].to(self.device) for k in ("input_boxes", "input_points", "input_labels") if k in enc}
        for k in ("input_boxes", "input_points"):
            if k in feed:
                feed[k] = feed[k].to(self.dtype)
        with torch.inference_mode():
            out = self.model(image_embeddings=image.embeddings, multimask_output=multimask, **feed)
        masks = self.processor.post_process_masks(out.pred_masks.float().cpu(), [list(image.original_size_hw)])[0]
        masks = masks.reshape(-1, *image.original_size_hw).numpy().astype(bool)
        scores = out.iou_scores.float().cpu().reshape(-1).numpy()
        return masks, scores

    # -- video ----------------------------------------------------------------------------
    def tracker(self) -> Sam2VideoTracker:
        """A streaming video tracker on the same checkpoint (loaded on first use)."""
        if self._tracker is None:
            self._tracker = Sam2VideoTracker.from_pretrained(self.model_id, self.device, dtype=self.dtype)
        return self._tracker

    def propagate(self, frames_rgb: Sequence[np.ndarray], first_mask: np.ndarray) -> list[np.ndarray]:
        """Masks of one object through ``frames_rgb``, seeded by ``first_mask`` on frame 0."""
        frames = list(frames_rgb)
        if not frames:
            return []
        if first_mask.shape != frames[0].shape[:2]:
            raise ValueError(f"first_mask is {first_mask.shape} but the frames are {frames[0].shape[:2]}")
        tracker = self.tracker()
        out = [tracker.start(frames[0], masks={1: first_mask})[1][0]]
        out += [tracker.track(fr)[1][0] for fr in frames[1:]]
        return out


class Sam2VideoTracker:
    """Streaming ``Sam2VideoModel``: seed objects on a frame, then track frame by frame."""

    def __init__(self, model: Any, processor: Any, *, device: str, dtype: Any) -> None:
        self.model = model
        self.processor = processor
        self.device = device
        self.dtype = dtype
        self._session: Any = None
        self._frame_idx = -1
        self._obj_ids: list[int] = []

    @classmethod
    def from_pretrained(cls, model_id_or_dir: str = DEFAULT_SAM2, device: str = "auto", *, dtype: Any = None) -> Sam2VideoTracker:
        from transformers import Sam2VideoModel, Sam2VideoProcessor

        dev = resolve_device(device)
        dtype = dtype if dtype is not None else resolve_dtype(dev, None, prefer="bfloat16")
        model = load_pretrained(Sam2VideoModel.from_pretrained, model_id_or_dir, option=SAM2_OPTION, dtype=dtype)
        processor = load_pretrained(Sam2VideoProcessor.from_pretrained, model_id_or_dir, option=SAM2_OPTION, need_config=False)
        return cls(model.to(dev).eval(), processor, device=dev, dtype=dtype)

    def _forget_old(self, frame_idx: int) -> None:
        """Bound memory on long streams: drop old frame pixels and outputs SAM 2 no longer reads."""
        keep = max(int(getattr(self.model.config, "max_object_pointers_in_encoder", 16)),
                   int(getattr(self.model.config, "num_maskmem", 7))) + 1
        session = self._session
        for idx in [i for i in (session.processed_frames or {}) if i < frame_idx]:
            session.processed_frames.pop(idx, None)
        for per_obj in session.output_dict_per_obj.values():
            old = per_obj["non_cond_frame_outputs"]
            for idx in [i for i in old if i < frame_idx - keep]:
                old.pop(idx, None)

    def _encode(self, rgb: np.ndarray) -> Any:
        return self.processor(images=_check_rgb(rgb), device=self.device, return_tensors="pt")

    def _step(self, inputs: Any) -> dict[int, tuple[np.ndarray, float]]:
        import torch

        with torch.inference_mode():  # the frame index is given: the session forgets old frames (_forget_old)
            out = self.model(inference_session=self._session, frame=inputs.pixel_values[0].to(self.dtype),
                             frame_idx=self._frame_idx)
        self._forget_old(int(out.frame_idx))
        masks = self.processor.post_process_masks([out.pred_masks.float()], original_sizes=inputs.original_sizes)[0]
        masks = masks.reshape(len(out.object_ids), *masks.shape[-2:]).cpu().numpy().astype(bool)
        logits = out.object_score_logits.float().reshape(-1).cpu().numpy()
        scores = 1.0 / (1.0 + np.exp(-logits))
        present = logits > 0  # SAM 2's occlusion head: the object is not in this frame
        return {
            int(oid): (masks[i] & bool(present[i]), float(scores[i])) for i, oid in enumerate(out.object_ids)
        }

    def start(
        self,
        rgb: np.ndarray,
        *,
        boxes: dict[int, Sequence[float]] | None = None,
        masks: dict[int, np.ndarray] | None = None,
    ) -> dict[int, tuple[np.ndarray, float]]:
        """Forget everything, seed objects (id → box or mask) on ``rgb``; masks on it."""
        if not boxes and not masks:
            raise ValueError("start() needs at least one object box or mask")
        self._session = self.processor.init_video_session(inference_device=self.device, dtype=self.dtype)
        self._frame_idx = 0
        inputs = self._encode(rgb)
        size = inputs.original_sizes[0]
        if boxes:
            ids = sorted(boxes)
            self.processor.add_inputs_to_inference_session(
                inference_session=self._session, frame_idx=0, obj_ids=ids,
                input_boxes=[[[float(v) for v in boxes[i]] for i in ids]], original_size=size,
            )
        if masks:  # one call for every object: the session keeps the objects of the latest call as "new inputs"
            ids = sorted(masks)
            self.processor.add_inputs_to_inference_session(
                inference_session=self._session, frame_idx=0, obj_ids=ids,
                input_masks=[np.asarray(masks[i], bool) for i in ids], original_size=size,
            )
        self._obj_ids = sorted(set(boxes or {}) | set(masks or {}))
        return self._step(inputs)

    def track(self, rgb: np.ndarray, *, masks: dict[int, np.ndarray] | None = None) -> dict[int, tuple[np.ndarray, float]]:
        """Segment the next frame from memory; ``{obj_id: (mask, presence score)}``.

        ``masks`` (object id → mask) re-prompts those objects on this frame with a mask, e.g. a
        person's correction: SAM 2 treats it as a conditioning frame and carries it forward.
        """
        if self._session is None:
            raise ProposerError("call .start(frame, boxes=...) before .track(frame)")
        unknown = sorted(set(masks or {}) - set(self._obj_ids))
        if unknown:
            raise ValueError(f"objects {unknown} were not seeded by start(); seed every object on the first frame")
        self._frame_idx += 1
        inputs = self._encode(rgb)
        if masks:
            ids = sorted(masks)
            self.processor.add_inputs_to_inference_session(
                inference_session=self._session, frame_idx=self._frame_idx, obj_ids=ids,
                input_masks=[np.asarray(masks[i], bool) for i in ids], original_size=inputs.original_sizes[0],
            )
        return self._step(inputs)
