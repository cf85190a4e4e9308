"""Synthetic JIGSAWS data with exact ground truth.

``generate_dataset`` writes videos, kinematics and a meta file in the JIGSAWS layout plus a
ground-truth sidecar; ``load_ground_truth`` reads that sidecar back as a
:class:`GroundTruth` (tips in pixels, camera and robot frames; per-frame tool masks and
depth; visibility) with the :class:`CameraModel` that rendered it.
"""

from labeltool.synth.camera import CameraModel
from labeltool.synth.dataset import generate_dataset
from labeltool.synth.ground_truth import GroundTruth, load_ground_truth

__all__ = ["CameraModel", "GroundTruth", "generate_dataset", "load_ground_truth"]
