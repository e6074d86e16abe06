"""Friction-cone estimator: the paper's H2* (normal forces) relaxed to H2.

Each phalanx still carries one force at the paper's contact point (H1*), but the force
may lean inside the friction cone ``|lambda_t| <= mu lambda_n`` (in the plane the cone
is the pair of edges ``n +- mu t``, so the linear description is exact). The torques
``tau = r f - E - G`` give ``n`` equations for ``2 m`` unknowns, so in general many
forces explain them equally well; the estimator takes, among the forces inside the
cones that explain ``tau`` best, the one with the least tangential force::

    minimise  ||A_n lambda_n + A_t lambda_t - tau||       over the cones,   then
    minimise  ||lambda_t||^2                             over those minimisers

(:func:`handmodel.estimation.relaxed.lexicographic_nnls`, exact, scipy only). When the paper's
hypotheses hold (``lambda_t = 0`` explains ``tau`` with ``lambda_n >= 0``) it returns
the paper's forces exactly; when they do not (the paper would clip a negative force),
it explains the torques with the least friction the cones allow. The tangential force
acts on the palmar surface (:func:`handmodel.estimation.relaxed.phalanx_surfaces`), so its moment
depends on the surface's height above the phalanx axis.

Use it through ``ContactEstimator(finger, ..., method="friction_cone", friction=mu)``
(:mod:`handmodel.estimation.methods.friction_cone`).
"""

from __future__ import annotations

import numpy as np

from .relaxed import RelaxedSolution, SurfaceColumns, assemble, fit_model

__all__ = ["solve_friction_cone"]


def solve_friction_cone(
    cols: SurfaceColumns, tau: np.ndarray, mu: float, *, solver: str = "auto", warm: bool = True
) -> RelaxedSolution:
    """Least-tangential forces inside the friction cones that best explain ``tau``.

    Args:
        cols: The phalanges' surface columns at the samples' postures
            (:func:`handmodel.estimation.relaxed.surface_columns`).
        tau: (N, n) generalised force to explain [N m].
        mu: Friction coefficient, >= 0.
        solver: ``"auto"``, ``"compiled"`` or ``"reference"``
            (:mod:`handmodel.estimation.relaxed_solver`); the results agree to round-off.
        warm: The compiled solver starts each sample from the previous sample's active
            set (checked, the same results; ``False``: every sample from scratch).

    Returns:
        The per-phalanx normal and tangential forces, their residual and points.
    """
    from .relaxed_solver import friction_cone, resolve_solver

    if resolve_solver(solver) == "compiled":
        return friction_cone(cols, tau, mu, warm=warm)
    N, m = tau.shape[0], cols.Na.shape[2]
    model = ("friction",) * m
    wrench = np.zeros((N, m, 3))
    residual = np.zeros_like(tau)
    for s in range(N):
        wrench[s], residual[s], _ = fit_model(cols, s, tau[s], model, mu)
    levels = np.full((N, m), "friction", dtype=object)
    return assemble(cols, wrench, residual, levels)
