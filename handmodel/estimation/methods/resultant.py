"""One resultant normal force per finger: what the torques determine on a coupled finger.

A finger with fewer coordinates ``n`` than phalanges ``m`` (one coordinate driving
several phalanges through ``<mimic>`` couplings or a linkage) gives ``n`` equations for
``m`` per-phalanx forces: they are not determined. What the torques do determine is a
single normal force and, with two or more coordinates, where it acts:

* The force acts on one phalanx ``k``, along that phalanx's contact direction ``d_k``
  (the default palmar normal, or ``contacts=`` of the finger), at the point
  ``p_k + t u_k`` of the line through its contact point ``p_k`` along the phalanx
  (``u_k``, base frame). Its generalised force is linear in the offset ``t`` [m]:
  ``F (b_k + t c_k)`` with ``b_k`` the contact map's column and
  ``c_k,i = omega_i . (u_k x d_k)`` (``omega_i`` the phalanx's angular Jacobian column).
  So ``(F, F t)`` is a linear least-squares fit of ``n`` equations in 2 unknowns.
* ``n >= 2``: on each phalanx the fit gives ``F`` and ``t``; the phalanx kept is the one
  whose fit explains the torques best with ``F >= 0`` and the point on the phalanx span.
  On each phalanx that moves two or more coordinates independently the fit is exact
  when ``n == 2``: the phalanges are told apart only by the sign and the span. The
  magnitude and the line of action (through ``point`` along ``direction``) are
  *determined* when exactly one phalanx explains the torques within ``fit_tolerance``
  (``ResultantDetails.located``); a phalanx that moves one coordinate only (e.g. the
  proximal one, below a coupled pair) explains them with a whole family of points
  whenever its arm does, and then counts as a second explanation.
* ``n == 1``: one equation: only the generalised force is determined. The resultant is
  reported at a stated line of action, the contact point of ``resultant_at`` (default:
  the distal phalanx), as ``F = tau / b``; ``located`` is ``False``. A force ``F'`` at
  another point with arm ``b'`` explains the same torque when ``F' b' = F b``.

The per-phalanx ``forces`` of the estimate hold the resultant on its phalanx and zero
elsewhere, ``points`` its point of application; on a finger with fewer coordinates than
phalanges the estimate is flagged ``underdetermined`` and not ``valid`` (the
per-phalanx split is not what the torques determine). :class:`ResultantDetails` holds
the resultant and its flags.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import UnknownNameError
from ..problem import ResultantDetails
from .located import check_tolerance
from .method import Method, Option, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["METHOD", "solve"]

#: Slack on the phalanx span [m] for a point found at its very end (round-off).
_SPAN_SLACK = 1e-9


def _link(value) -> str:
    return str(value)


def _maps(problem: EstimationProblem, finger):
    """(N, n, m) arms ``b`` and offset rates ``c`` [m, -], (N, m, 3) ``u``, (m,) start offset."""
    _, rotations, jac = finger.kinematics(problem.q)
    u = np.einsum("nkij,kj->nki", rotations, finger.phalanx_directions)
    ud = np.cross(u, problem.directions)  # (N, m, 3)
    c = np.einsum("nkc,nkci->nik", ud, jac[:, :, 3:])
    along = np.einsum(
        "kc,kc->k", finger.contact_points_local - finger.phalanx_starts, finger.phalanx_directions
    )
    return problem.A, c, u, along


def _fit(b: np.ndarray, c: np.ndarray, tau: np.ndarray):
    """Least squares ``[b c] [F, M] = tau`` per sample and phalanx.

    Returns ``F`` (N, m) [N], ``t = M / F`` (N, m) [m], residual norms (N, m) [N m] and
    whether the two columns are independent (N, m).
    """
    bb = np.einsum("nik,nik->nk", b, b)
    cc = np.einsum("nik,nik->nk", c, c)
    bc = np.einsum("nik,nik->nk", b, c)
    bt = np.einsum("nik,ni->nk", b, tau)
    ct = np.einsum("nik,ni->nk", c, tau)
    det = bb * cc - bc**2
    ok = det > 1e-12 * np.maximum(bb * cc, 1e-300)
    safe = np.where(ok, det, 1.0)
    F = np.where(ok, (cc * bt - bc * ct) / safe, 0.0)
    M = np.where(ok, (bb * ct - bc * bt) / safe, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ok & (F != 0), M / np.where(F != 0, F, 1.0), 0.0)
    fitted = F[:, None, :] * b + M[:, None, :] * c
    res = np.linalg.norm(fitted - tau[:, :, None], axis=1)
    return F, t, res, ok


def _family(b: np.ndarray, tau: np.ndarray, tol: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """(N,) how many phalanges with dependent columns explain ``tau`` along their arm."""
    bb = np.einsum("nik,nik->nk", b, b)
    F = np.einsum("nik,ni->nk", b, tau) / np.where(bb > 0, bb, 1.0)
    res = np.linalg.norm(F[:, None, :] * b - tau[:, :, None], axis=1)
    return np.sum(~ok & (bb > 0) & (F >= 0) & (res <= tol[:, None]), axis=1)


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """The resultant normal force, on one phalanx, where the torques put it."""
    fg = estimator.finger
    opts = estimator.options
    N, n, m = problem.A.shape
    tau = problem.tau
    b, c, u, along = _maps(problem, fg)
    rf = np.linalg.norm(estimator.transmission.torque(problem.f), axis=-1)
    scale = np.maximum(np.maximum(np.linalg.norm(tau, axis=-1), rf), 1e-300)
    tol = opts["fit_tolerance"] * scale
    rows = np.arange(N)
    if n >= 2:
        F, t, res, ok = _fit(b, c, tau)
        pos = along[None, :] + t
        on_span = (pos >= -_SPAN_SLACK) & (pos <= fg.phalanx_lengths[None, :] + _SPAN_SLACK)
        candidate = ok & (F >= 0) & on_span
        score = np.where(candidate, res, np.inf)
        fallback = np.where(ok, res, np.inf)
        k = np.where(candidate.any(axis=1), score.argmin(axis=1), fallback.argmin(axis=1))
        explains = candidate & (res <= tol[:, None])
        # a phalanx whose two columns are dependent (it moves one coordinate only)
        # explains the torques with a family of points when its arm alone does
        located = explains[rows, k] & (explains.sum(axis=1) + _family(b, tau, tol, ok) == 1)
        magnitude, offset, residual_norm = F[rows, k], t[rows, k], res[rows, k]
        explained = explains[rows, k]
    else:
        k = np.full(N, _reference(fg, opts["resultant_at"]))
        arm = b[rows, 0, k]
        with np.errstate(divide="ignore", invalid="ignore"):
            magnitude = np.where(arm != 0, tau[:, 0] / np.where(arm != 0, arm, 1.0), 0.0)
        offset = np.zeros(N)
        residual_norm = np.abs(magnitude * arm - tau[:, 0])
        explained = (residual_norm <= tol) & (magnitude >= 0)
        located = np.zeros(N, bool)
    point = problem.points[rows, k] + offset[:, None] * u[rows, k]
    raw = np.zeros((N, m))
    raw[rows, k] = magnitude
    points = problem.points.copy()
    points[rows, k] = point
    residual = magnitude[:, None] * (b[rows, :, k] + offset[:, None] * c[rows, :, k]) - tau
    residual = np.where(magnitude[:, None] >= 0, residual, -tau)  # clipped to zero force
    details = ResultantDetails(
        phalanx=k.astype(int),
        magnitude=np.maximum(magnitude, 0.0),
        point=point,
        direction=problem.directions[rows, k],
        position=along[k] + offset,
        located=located,
        explained=explained,
        residual_norm=np.linalg.norm(residual, axis=-1),
    )
    return Solution(
        forces=np.maximum(raw, 0.0), raw=raw, details=details, residual=residual, points=points
    )


def _reference(finger, link: str | None) -> int:
    """Index of the phalanx ``link`` (``None``: the distal one)."""
    if link is None:
        return finger.m - 1
    if link not in finger.phalanges:
        raise UnknownNameError(
            "phalanx", link, finger.phalanges, "give resultant_at=<one of the phalanx links>"
        )
    return list(finger.phalanges).index(link)


METHOD = Method(
    name="resultant",
    summary="one normal force per finger and, with 2+ coordinates, its line of action: "
    "what the torques determine when coordinates are fewer than phalanges",
    solve=solve,
    options=(
        Option(
            "resultant_at",
            "phalanx link whose contact point is the stated line of action on a "
            "one-coordinate finger (None: the distal phalanx)",
            check=_link,
        ),
        Option(
            "fit_tolerance",
            "torque residual, relative to max(|tau|, |r f|), under which a contact model "
            "explains a sample",
            default=1e-6,
            check=check_tolerance,
        ),
    ),
    details=ResultantDetails,
)
