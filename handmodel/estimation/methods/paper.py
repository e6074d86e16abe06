"""The paper's estimator (eq. 19): ``lambda = [J_r^{-T} tau]^+``.

One normal force per phalanx at its contact point (H1*, H2*); the square contact map is
inverted (triangular maps by substitution, in chunks) and negative components are
clipped to zero. Exactly singular samples and non-square maps get the minimum-norm
solution (Moore-Penrose pseudo-inverse).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ... import _linalg
from .method import Method, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["METHOD", "solve"]


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """``[A^{-1} tau]^+`` per sample (pseudo-inverse for a non-square ``A``)."""
    A, tau = problem.A, problem.tau
    square = A.shape[1] == A.shape[2]
    raw = _linalg.solve_square(A, tau) if square else _linalg.pinv_solve(A, tau)
    return Solution(forces=np.maximum(raw, 0.0), raw=raw)


METHOD = Method(
    name="paper",
    summary="lambda = [J_r^-T tau]^+ (eq. 19): normal forces at the paper's points, "
    "negative components clipped",
    solve=solve,
    streamable=True,
    stops=True,
    clips=True,
)
