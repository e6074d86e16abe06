"""What the two methods relaxing H1*/H2* share: the friction option and their results."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import ParameterError
from ..problem import RelaxedDetails
from .method import Option, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem
    from ..relaxed import RelaxedSolution, SurfaceColumns


def check_friction(value) -> float:
    """A friction coefficient ``mu`` >= 0 [-], as ``float``."""
    if not (np.isfinite(value) and value >= 0):
        raise ParameterError(f"friction must be a coefficient >= 0, got {value}")
    return float(value)


def check_solver(value) -> str:
    """One of :data:`handmodel.estimation.relaxed_solver.SOLVERS`."""
    from ..relaxed_solver import check_solver as check

    return check(value)


#: The ``solver`` option both relaxed methods take.
SOLVER = Option(
    "solver",
    '"auto" (compiled where numba is installed), "compiled" or "reference" (SciPy): '
    "the same results to round-off",
    default="auto",
    check=check_solver,
)


def columns(problem: EstimationProblem, estimator: ContactEstimator) -> SurfaceColumns:
    """The palmar-surface columns of the estimator's finger at the problem's postures
    (one matrix product per chunk on a planar chain:
    :mod:`handmodel.estimation._relaxed_columns`)."""
    from .._relaxed_columns import columns as planar_columns
    from ..relaxed_fused import PreparedProblem

    if isinstance(problem, PreparedProblem):  # built compiled, with its columns
        cols = problem.prepared_columns()
        if cols is not None:
            return cols
    return planar_columns(estimator, problem.q, problem.A)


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
