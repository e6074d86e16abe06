"""What the two methods relaxing H1*/H2* share: the friction option and their results."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import ParameterError
from ..problem import RelaxedDetails
from .method import Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem
    from ..relaxed import RelaxedSolution, SurfaceColumns


def check_friction(value) -> float:
    """A friction coefficient ``mu`` >= 0 [-], as ``float``."""
    if not (np.isfinite(value) and value >= 0):
        raise ParameterError(f"friction must be a coefficient >= 0, got {value}")
    return float(value)


def columns(problem: EstimationProblem, estimator: ContactEstimator) -> SurfaceColumns:
    """The palmar-surface columns of the estimator's finger at the problem's postures."""
    from ..relaxed import surface_columns

    return surface_columns(estimator.finger, problem.q, estimator.surfaces, problem.A)


def solution(sol: RelaxedSolution, *, levels: bool) -> Solution:
    """A method :class:`Solution` from a relaxed solver's result (``levels``: keep them)."""
    details = RelaxedDetails(
        tangential=sol.tangential,
        tangents=sol.tangents,
        location=sol.location,
        levels=sol.levels if levels else None,
    )
    return Solution(
        forces=sol.forces,
        raw=sol.forces,
        details=details,
        residual=sol.residual,
        points=sol.points,
    )
