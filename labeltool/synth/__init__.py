"""Synthetic JIGSAWS data with exact ground truth.

``generate_dataset`` writes videos, kinematics and a meta file in the JIGSAWS layout plus a
ground-truth sidecar; ``load_ground_truth`` reads that sidecar back as a
:class:`GroundTruth` (tips in pixels, camera and robot frames; per-frame tool masks and
depth; visibility) with the :class:`CameraModel` that rendered it. ``scene`` picks the look
(:data:`SCENES`, see :mod:`labeltool.synth.presets`); :func:`dataset_stats` measures the
frames of a dataset the way real JIGSAWS frames were measured (:mod:`labeltool.synth.stats`).
"""

from labeltool.synth.camera import CameraModel
from labeltool.synth.dataset import generate_dataset
from labeltool.synth.ground_truth import GroundTruth, load_ground_truth
from labeltool.synth.presets import DEFAULT_SCENE, SCENE_CHOICES, SCENES
from labeltool.synth.stats import REAL_RANGES, dataset_stats, frame_stats

__all__ = ["DEFAULT_SCENE", "REAL_RANGES", "SCENES", "SCENE_CHOICES", "CameraModel", "GroundTruth", "dataset_stats",
           "frame_stats", "generate_dataset", "load_ground_truth"]
