"""The one error type of the 3D evaluation: bad input the user can fix."""

from __future__ import annotations


class EvaluationError(ValueError):
    """An evaluation cannot run as asked; the message names the problem and the fix."""
