"""Contact detection and location: the paper's H1* (midpoint) relaxed to H1.

The solver is :func:`handmodel.estimation.located.solve_located` (see
:mod:`handmodel.estimation.located` for the contact models and the selection
criterion); it is imported on the first solve.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import ParameterError
from ..problem import RelaxedDetails
from ._relaxed import SOLVER, check_friction, columns, solution
from .method import Method, Option, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["METHOD", "solve"]


def check_criterion(value) -> str:
    """One of :data:`handmodel.estimation.located.CRITERIA`."""
    from ..located import CRITERIA

    if value not in CRITERIA:
        raise ParameterError(f"unknown criterion {value!r}; choose one of {', '.join(CRITERIA)}")
    return value


def check_tolerance(value) -> float:
    """A relative torque residual >= 0 [-], as ``float``."""
    if not (np.isfinite(value) and value >= 0):
        raise ParameterError(f"fit_tolerance must be >= 0, got {value}")
    return float(value)


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """Detect the phalanges in contact, locate each contact, estimate its force."""
    from ..located import solve_located

    opts = estimator.options
    sol = solve_located(
        columns(problem, estimator),
        problem.tau,
        opts["friction"] or 0.0,
        tolerance=opts["fit_tolerance"],
        criterion=opts["criterion"],
        scale=np.linalg.norm(estimator.transmission.torque(problem.f), axis=-1),
        solver=opts["solver"],
    )
    return solution(sol, levels=True)


def conditional(
    problem: EstimationProblem, estimator: ContactEstimator, details: RelaxedDetails
) -> np.ndarray:
    """(N, m) normal forces [N] of the contact model ``details.levels`` chose per sample."""
    from ..relaxed import fit_model

    if details.levels is None:
        raise ParameterError(
            "the details carry no relaxation levels; give the details of a 'located' estimate"
        )
    cols = columns(problem, estimator)
    mu = estimator.options["friction"] or 0.0
    out = np.zeros((problem.size, estimator.finger.m))
    for s, row in enumerate(details.levels):
        model = tuple(lv or None for lv in row)
        wrench, _, _ = fit_model(cols, s, problem.tau[s], model, mu)
        out[s] = np.maximum(wrench[:, 0], 0.0)
    return out


METHOD = Method(
    name="located",
    summary="H1 (and H2) relaxed: which phalanges touch, where on their palmar faces, "
    "with what force",
    solve=solve,
    options=(
        Option(
            "friction",
            "friction coefficient mu >= 0 (None: normal forces only)",
            check=check_friction,
        ),
        Option(
            "fit_tolerance",
            "torque residual, relative to max(|tau|, |r f|), under which a contact model "
            "explains a sample",
            default=1e-6,
            check=check_tolerance,
        ),
        Option(
            "criterion",
            '"parameters" (fewest parameters, then closest to H1*/H2*) or "contacts" '
            "(fewest contacts first)",
            default="parameters",
            check=check_criterion,
        ),
        SOLVER,
    ),
    details=RelaxedDetails,
    surfaces=True,
    conditional=conditional,
)
