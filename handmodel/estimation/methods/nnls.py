"""Non-negative least squares: ``min ||J_r^T lambda - tau||`` subject to ``lambda >= 0``.

The paper's contact model (H1*, H2*) with the sign constraint inside the solve rather
than clipped afterwards (SciPy's NNLS, one sample at a time). Where the paper's
solution is non-negative both agree; elsewhere NNLS explains the torques as well as
non-negative forces can.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import SolverError
from .method import Method, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["METHOD", "solve"]


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """Non-negative least-squares forces per sample."""
    from scipy.optimize import nnls

    A, tau = problem.A, problem.tau
    out = np.empty((A.shape[0], A.shape[2]))
    for s in range(A.shape[0]):
        try:
            out[s], _ = nnls(A[s], tau[s])
        except RuntimeError as e:  # iteration limit
            raise SolverError(f"non-negative least squares failed at sample {s}: {e}") from e
    return Solution(forces=out, raw=out)


METHOD = Method(
    name="nnls",
    summary="min ||J_r^T lambda - tau|| subject to lambda >= 0: the paper's contact "
    "model with the sign inside the solve",
    solve=solve,
    streamable=True,
    stops=True,
)
