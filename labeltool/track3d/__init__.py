"""3D tooltip tracking evaluation (the paper's sections 2.2 and 3).

Tips per frame and tool from the store (a label source) → depth at the tip (a depth
backend, cached) → camera coordinates (``paper`` or ``pinhole``) → a per-tool least-squares
fit ``Xw = Xc·R + t`` on sampled frames → world tips for all other frames → MAE, RMSE,
displacement and the TAPVid-3D 3D-AJ / APD / occlusion accuracy against the kinematics.

Pure cores: :mod:`.metrics`, :mod:`.fit`, :mod:`.camera`, :mod:`.tipdepth`, :mod:`.score`.
I/O: :mod:`.data`, :mod:`.sources`, :mod:`.depth`, :mod:`.evaluate`, :mod:`.report`.
"""

from labeltool.track3d.errors import EvaluationError
from labeltool.track3d.fit import AffineFit, FitError, fit_affine, sample_fit_indices
from labeltool.track3d.metrics import (
    THRESHOLDS_PX,
    intrinsics_for_short_side,
    regression_errors,
    tapvid3d_metrics,
)

__all__ = [
    "THRESHOLDS_PX", "AffineFit", "EvaluationError", "FitError", "fit_affine", "intrinsics_for_short_side",
    "regression_errors", "sample_fit_indices", "tapvid3d_metrics",
]
