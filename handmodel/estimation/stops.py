"""Joint stops: samples where a coordinate rests on one of its limits.

A coordinate at its lower limit ``l`` may carry a stop reaction ``rho_i >= 0`` (the stop
pushing it up), at its upper limit ``u`` a reaction ``rho_i <= 0``, as in
:mod:`handmodel.sim.quasistatic`. The balance of the estimators then gains one unknown
per coordinate at a stop::

    J_r^T lambda - rho = tau,      tau = r f - E(q) - G(q)  [N m]

so ``J_r^T`` no longer determines every force: a phalanx's force is *determined* only
if every non-negative solution ``(lambda >= 0, rho with the stops' signs)`` of the
balance gives it the same value. :func:`solve_at_stops` solves the augmented balance by
non-negative least squares (the fitted torques are unique, the solution may not be)
and bounds each force over the set of solutions that fit equally well by two linear
programmes (scipy's HiGHS); a force whose bounds meet, or that the null space of the
augmented map does not reach, is determined.

A coordinate is *at a stop* when it lies within ``tol`` [rad] of (or beyond) its limit:
:func:`at_limit`, ``-1`` at the lower limit, ``+1`` at the upper one, ``0`` free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError, SolverError

__all__ = ["StopSolution", "at_limit", "solve_at_stops"]


def at_limit(q: np.ndarray, lower, upper, tol: float) -> np.ndarray:
    """(N, n) int8: ``-1`` where a coordinate is within ``tol`` [rad] of (or below) its
    lower limit, ``+1`` of (or above) its upper limit, else ``0``.

    Args:
        q: (N, n) coordinates [rad].
        lower, upper: (n,) coordinate limits [rad] (``-inf``/``inf``: none).
        tol: Tolerance [rad], >= 0.

    Raises:
        ParameterError: ``tol`` negative or not finite.
    """
    tol = float(tol)
    if not (np.isfinite(tol) and tol >= 0):
        raise ParameterError(f"limit_tol must be a finite number >= 0 [rad], got {tol}")
    q = np.asarray(q, float)
    lo = np.asarray(lower, float)
    hi = np.asarray(upper, float)
    out = np.zeros(q.shape, np.int8)
    out[q >= hi - tol] = 1
    out[q <= lo + tol] = -1  # a coordinate range narrower than 2 tol reads as the lower stop
    return out


def beyond(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float) -> np.ndarray:
    """(N,) samples with a coordinate more than ``tol`` [rad] outside its limits."""
    q = np.atleast_2d(q)
    with np.errstate(invalid="ignore"):
        return np.any((q < lower - tol) | (q > upper + tol), axis=1)


@dataclass(frozen=True)
class StopSolution:
    """The augmented balance solved for K samples at a stop.

    Attributes:
        forces: (K, m) a non-negative solution's forces [N] (scipy's NNLS).
        reaction: (K, n) its stop reactions ``rho`` [N m] (``>= 0`` at a lower stop,
            ``<= 0`` at an upper one, 0 off the stops).
        residual: (K, n) ``J_r^T forces - rho - tau`` [N m].
        lower, upper: (K, m) least and greatest force of each phalanx over the solutions
            that fit as well [N].
        determined: (K, m) the force is the same in every such solution.
    """

    forces: np.ndarray
    reaction: np.ndarray
    residual: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    determined: np.ndarray


def solve_at_stops(
    A: np.ndarray, tau: np.ndarray, stops: np.ndarray, rtol: float = 1e-9
) -> StopSolution:
    """Solve ``A lambda - rho = tau`` with the stops' reactions as unknowns.

    Args:
        A: (K, n, m) contact maps ``J_r^T`` [m].
        tau: (K, n) torques [N m].
        stops: (K, n) :func:`at_limit` codes.
        rtol: Bounds closer than ``rtol max(1 N, |upper|)`` count as met.

    Raises:
        SolverError: The least-squares or linear programme fails.
    """
    from scipy.optimize import linprog, nnls

    K, n, m = A.shape
    forces = np.zeros((K, m))
    reaction = np.zeros((K, n))
    lower = np.zeros((K, m))
    upper = np.zeros((K, m))
    determined = np.zeros((K, m), bool)
    simple = _one_torque(A, tau, stops)
    if simple.any():  # in closed form: what the programmes below would return
        b, t = A[simple, 0, :], tau[simple, 0]
        hi = t[:, None] / b
        lower[simple] = hi if m == 1 else 0.0
        upper[simple] = hi
        forces[simple, -1] = hi[:, -1]  # one solution: all of it on the last phalanx
        determined[simple] = upper[simple] - lower[simple] <= rtol * np.maximum(1.0, hi)
    for s in np.flatnonzero(~simple):
        idx = np.flatnonzero(stops[s])
        sign = -stops[s, idx].astype(float)  # rho = sign * (x >= 0)
        B = np.zeros((n, len(idx)))
        B[idx, np.arange(len(idx))] = sign
        M = np.hstack([A[s], -B])  # A lambda - rho
        try:
            x, _ = nnls(M, tau[s])
        except RuntimeError as e:
            raise SolverError(f"stop-reaction least squares failed at sample {s}: {e}") from e
        fit = M @ x
        forces[s] = x[:m]
        reaction[s, idx] = sign * x[m:]
        # forces the null space of M does not reach are the same in every solution
        _, sv, vt = np.linalg.svd(M)
        rank = int(np.sum(sv > 1e-12 * max(sv.max(initial=0.0), 1e-300)))
        null = vt[rank:, :m]
        reach = np.abs(null).max(axis=0, initial=0.0)
        # the programmes run on torques scaled to order 1 (HiGHS takes values above 1e20
        # as infinite), their solutions scaled back: the bounds are linear in the torques
        k = float(np.abs(fit).max(initial=0.0)) or 1.0
        for j in range(m):
            if reach[j] <= 1e-12:
                lower[s, j] = upper[s, j] = x[j]
                determined[s, j] = True
                continue
            c = np.zeros(M.shape[1])
            c[j] = 1.0
            lo = linprog(c, A_eq=M, b_eq=fit / k, bounds=(0, None), method="highs")
            hi = linprog(-c, A_eq=M, b_eq=fit / k, bounds=(0, None), method="highs")
            if lo.status == 3 or hi.status == 3:  # unbounded: no upper bound on the force
                lower[s, j] = 0.0 if lo.status == 3 else lo.x[j] * k
                upper[s, j] = np.inf
                continue
            if not (lo.success and hi.success):
                raise SolverError(
                    f"bounding the force on phalanx {j} at sample {s} failed: "
                    f"{lo.message if not lo.success else hi.message}"
                )
            lower[s, j] = min(lo.x[j] * k, x[j])
            upper[s, j] = max(hi.x[j] * k, x[j])
            determined[s, j] = upper[s, j] - lower[s, j] <= rtol * max(1.0, upper[s, j])
    residual = np.einsum("kij,kj->ki", A, forces) - reaction - tau
    return StopSolution(forces, reaction, residual, lower, upper, determined)


def _one_torque(A: np.ndarray, tau: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """(K,) samples the closed form solves: one coordinate, off its stops, every arm
    positive and a torque >= 0 (a coupled finger closing). There every non-negative
    solution of ``b . lambda = tau`` fits exactly, and they form the simplex whose
    vertices are ``tau / b_j`` on one phalanx: ``lambda_j`` spans ``[0, tau / b_j]``
    (exactly ``tau / b_j`` on a single phalanx)."""
    if A.shape[1] != 1:
        return np.zeros(len(A), bool)
    with np.errstate(invalid="ignore"):
        return (stops[:, 0] == 0) & np.all(A[:, 0, :] > 0, axis=1) & (tau[:, 0] >= 0)
