"""Forces inside friction cones, least tangential: the paper's H2* relaxed to H2.

The solver is :func:`handmodel.estimation.friction.solve_friction_cone` (see
:mod:`handmodel.estimation.friction` for the formulation); it is imported on the first
solve.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..problem import RelaxedDetails
from ._relaxed import SOLVER, check_friction, columns, solution
from .method import Method, Option, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["METHOD", "solve"]


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """Least-tangential forces inside the cones that best explain ``tau``."""
    from ..friction import solve_friction_cone

    mu = estimator.options["friction"]
    return solution(
        solve_friction_cone(
            columns(problem, estimator), problem.tau, mu, solver=estimator.options["solver"]
        ),
        levels=False,
    )


METHOD = Method(
    name="friction_cone",
    summary="H2 relaxed: forces inside friction cones at the paper's points, least "
    "tangential force",
    solve=solve,
    options=(
        Option(
            "friction",
            "friction coefficient mu >= 0 of the linearised cone |lambda_t| <= mu lambda_n",
            check=check_friction,
            required=True,
            hint="the friction coefficient: friction=mu (e.g. 0.5)",
        ),
        SOLVER,
    ),
    details=RelaxedDetails,
    surfaces=True,
)
