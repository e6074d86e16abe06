"""The naive baseline of the paper's eq. (6): full planar wrenches, minimum norm.

Every phalanx carries a full planar wrench at its contact point: a force along the
phalanx, a force along the normal [N] and a moment about the flexion axis [N m]. The
``3 m`` unknowns are fitted to the ``n`` torques by Moore-Penrose pseudo-inverse, with
the moment scaled by a characteristic length ``l_c`` [m] so that the minimum norm
weighs forces and moments alike. It reproduces the failure of the paper's Fig. 3: the
minimum-norm wrench's line of action can cross the phalanx axis outside the phalanx.
The estimate reports the normal components (clipped at zero) and :class:`PinvDetails`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...exceptions import ParameterError
from ..problem import PinvDetails
from .method import Method, Option, Solution

if TYPE_CHECKING:
    from ..estimator import ContactEstimator
    from ..problem import EstimationProblem

__all__ = ["METHOD", "solve"]


def _length(value) -> float:
    value = float(value)
    if not value > 0:
        raise ParameterError("characteristic_length must be > 0 [m]")
    return value


def _wrench_map(finger, q: np.ndarray, directions: np.ndarray, lc: float):
    """(N, n, 3 m) generalised force per unit wrench component, and the phalanx axes."""
    N, m = len(q), finger.m
    _, rotations, jac = finger.kinematics(q)
    u_local = finger.phalanx_directions
    u = np.einsum("nkij,kj->nki", rotations, u_local)  # phalanx direction, base frame
    _, _, Jp = finger.contact_frames(q)
    Jw = jac[:, :, 3:]  # (N, m, 3, n)
    W = np.empty((N, finger.n, 3 * m))
    W[:, :, 0::3] = np.einsum("nkc,nkci->nik", u, Jp)
    W[:, :, 1::3] = np.einsum("nkc,nkci->nik", directions, Jp)
    W[:, :, 2::3] = lc * np.einsum("c,nkci->nik", finger.flexion_axis, Jw)
    return W, u_local


def _off_phalanx(finger, wrenches: np.ndarray, u_local: np.ndarray):
    """Line-of-action offset from the contact point [m] and whether it misses the phalanx."""
    Fu, Fn, M = wrenches[..., 0], wrenches[..., 1], wrenches[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(np.abs(Fn) > 1e-15, M / Fn, np.inf)
    start = finger.phalanx_starts
    cpt = finger.contact_points_local
    along = np.einsum("kc,kc->k", cpt - start, u_local)
    length = finger.phalanx_lengths
    pos = along + offset
    off = ((pos < 0) | (pos > length) | ~np.isfinite(pos)) & (np.hypot(Fu, Fn) > 1e-12)
    return offset, off


def solve(problem: EstimationProblem, estimator: ContactEstimator) -> Solution:
    """Minimum-norm planar wrenches; the normal components as the forces."""
    fg = estimator.finger
    lc = estimator.options["characteristic_length"]
    if lc is None:
        lc = float(np.mean(fg.phalanx_lengths))
    W, u_local = _wrench_map(fg, problem.q, problem.directions, lc)
    x = np.einsum("nij,nj->ni", np.linalg.pinv(W), problem.tau)
    wrenches = x.reshape(problem.size, fg.m, 3).copy()
    wrenches[..., 2] *= lc
    offset, off = _off_phalanx(fg, wrenches, u_local)
    raw = wrenches[..., 1]
    details = PinvDetails(wrenches=wrenches, line_offset=offset, off_phalanx=off)
    return Solution(forces=np.maximum(raw, 0.0), raw=raw, details=details)


METHOD = Method(
    name="pinv",
    summary="the naive baseline of eq. (6): minimum-norm planar wrenches on every "
    "phalanx by pseudo-inverse",
    solve=solve,
    options=(
        Option(
            "characteristic_length",
            "length [m] scaling moments against forces in the minimum norm "
            "(None: the mean phalanx length)",
            check=_length,
        ),
    ),
    details=PinvDetails,
    clips=True,
)
