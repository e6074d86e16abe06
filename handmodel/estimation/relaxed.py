"""Shared machinery of the estimators that relax the paper's H1* and H2*.

The paper assumes one force per phalanx, at its midpoint, normal to it. The relaxed
estimators (:mod:`handmodel.estimation.friction`,
:mod:`handmodel.estimation.located`) let the force lean
inside a friction cone and/or slide along the phalanx's palmar surface. In the plane
both relaxations are *linear* once the force is written with nonnegative generators:

* a force inside the linearised friction cone ``|t| <= mu n`` (exact in 2-D, where the
  cone has two edges) is ``c+ (n + mu t) + c- (n - mu t)`` with ``c+-, c- >= 0``;
* a force whose line of action crosses the palmar segment ``[a, b]`` anywhere, along
  the normal, is ``c_a n`` at ``a`` plus ``c_b n`` at ``b`` with ``c_a, c_b >= 0``: the
  location ``u = c_b / (c_a + c_b)`` in [0, 1];
* both at once: four generators, one per segment end and cone edge. The set of their
  nonnegative combinations is exactly the set of planar wrenches whose normal part is
  ``>= 0``, whose line of action meets the segment and which lie inside the cone
  (the section at unit normal force is the rectangle ``[-mu, mu] x [0, 1]``, the convex
  hull of the four generators), so a distributed contact patch on the segment is
  represented by its resultant too.

A tangential force along the surface has the same moment wherever it acts on the
segment (its line of action is the surface line), so its generalised force depends on
the surface's height above the phalanx axis, not on ``u``; that height comes from the
URDF collision geometry (:func:`phalanx_surfaces`).

Among the solutions that explain the torques equally well, the relaxed estimators take
the one closest to the paper's hypotheses (:func:`lexicographic_nnls`): first the
smallest torque residual over the constraint set, then, among those (the fitted torque
is unique; the forces need not be), the smallest penalty

    sum_j  lambda_t,j^2 + (lambda_n,j (u_j - u*_j))^2        [N^2]

where ``u*_j`` is the position of the paper's contact point (H1*) on the segment: the
tangential force and the force times the fraction of the segment by which it moved.
It is zero exactly when H1* and H2* hold, so such forces are recovered exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError, SolverError
from ..model.finger import Finger
from .surfaces import PhalanxSurface, phalanx_surfaces

__all__ = ["LEVELS", "PhalanxSurface", "lexicographic_nnls", "phalanx_surfaces"]

#: Relaxation levels of one phalanx's contact and their number of free parameters:
#: ``fixed`` (H1*, H2*: normal force at the paper's point), ``friction`` (H1*, H2:
#: inside the cone at that point), ``located`` (H1, H2*: normal force anywhere on the
#: segment), ``free`` (H1, H2: both).
LEVELS = {"fixed": 1, "friction": 2, "located": 2, "free": 3}

#: Ridge on the generator coefficients in the second stage [-]: only breaks ties
#: between generator combinations that give the same wrench.
_RIDGE = 1e-10


@dataclass(frozen=True)
class SurfaceColumns:
    """Generalised force per newton of the elementary forces of every phalanx.

    Attributes:
        Na: (N, n, m) normal force at the segment start ``u = 0`` [m].
        Nb: (N, n, m) normal force at the segment end ``u = 1`` [m].
        T: (N, n, m) tangential force along the segment (any ``u``) [m].
        fixed: (N, n, m) the finger's own contact (H1*, H2*): ``problem.A``.
        a, b: (N, m, 3) segment ends in the base frame [m].
        normals, tangents: (N, m, 3) unit vectors in the base frame.
        anchor: (m,) ``u*`` of each phalanx.
    """

    Na: np.ndarray
    Nb: np.ndarray
    T: np.ndarray
    fixed: np.ndarray
    a: np.ndarray
    b: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    anchor: np.ndarray


def surface_columns(finger: Finger, q: np.ndarray, surfaces, fixed: np.ndarray) -> SurfaceColumns:
    """Columns of the elementary forces on each phalanx's palmar segment at postures ``q``.

    A force ``F`` (base frame) that phalanx ``k`` exerts on the object at the point
    ``p`` fixed to it contributes ``J_p(q)^T F`` to ``r f - E - G``, with ``J_p`` the
    point's reduced translational Jacobian (the same convention as ``J_r^T``).
    """
    origins, rotations, jac = finger.kinematics(q)
    a_loc = np.array([s.start for s in surfaces])
    b_loc = np.array([s.end for s in surfaces])
    n_loc = np.array([s.normal for s in surfaces])
    t_loc = np.array([s.tangent for s in surfaces])
    ra = np.einsum("nkij,kj->nki", rotations, a_loc)
    rb = np.einsum("nkij,kj->nki", rotations, b_loc)
    nb = np.einsum("nkij,kj->nki", rotations, n_loc)
    tb = np.einsum("nkij,kj->nki", rotations, t_loc)
    Jv, Jw = jac[:, :, :3], jac[:, :, 3:]

    def col(r, d):
        return np.einsum("nkci,nkc->nik", Jv, d) + np.einsum("nkci,nkc->nik", Jw, np.cross(r, d))

    return SurfaceColumns(
        Na=col(ra, nb),
        Nb=col(rb, nb),
        T=col(ra, tb),
        fixed=fixed,
        a=origins + ra,
        b=origins + rb,
        normals=nb,
        tangents=tb,
        anchor=np.array([s.anchor for s in surfaces]),
    )


def generators(cols: SurfaceColumns, s: int, k: int, level: str, mu: float):
    """Generator columns of phalanx ``k`` at sample ``s`` and their wrench map.

    Returns:
        G: (n, p) generator columns [m].
        W: (3, p) map from generator coefficients to ``(lambda_n, lambda_t,
        lambda_n u)`` [N].
    """
    Na, Nb, T = cols.Na[s, :, k], cols.Nb[s, :, k], cols.T[s, :, k]
    us = cols.anchor[k]
    if level == "fixed":
        return cols.fixed[s, :, k, None], np.array([[1.0], [0.0], [us]])
    if level == "friction":
        Ns = (1 - us) * Na + us * Nb
        G = np.column_stack([Ns + mu * T, Ns - mu * T])
        return G, np.array([[1.0, 1.0], [mu, -mu], [us, us]])
    if level == "located":
        return np.column_stack([Na, Nb]), np.array([[1.0, 1.0], [0.0, 0.0], [0.0, 1.0]])
    if level == "free":
        G = np.column_stack([Na + mu * T, Na - mu * T, Nb + mu * T, Nb - mu * T])
        W = np.array([[1.0, 1.0, 1.0, 1.0], [mu, -mu, mu, -mu], [0.0, 0.0, 1.0, 1.0]])
        return G, W
    raise ParameterError(f"unknown relaxation level {level!r}; choose one of {list(LEVELS)}")


def penalty_rows(W: np.ndarray, anchor: float) -> np.ndarray:
    """(2, p) rows giving ``lambda_t`` and ``lambda_n (u - u*)`` from the coefficients."""
    return np.vstack([W[1], W[2] - anchor * W[0]])


# ---------------------------------------------------------------------- solver
def _nnls(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    from scipy.optimize import nnls

    try:
        x, _ = nnls(A, b, maxiter=50 * max(A.shape[1], 1))
    except RuntimeError as e:  # iteration limit
        raise SolverError(f"non-negative least squares did not converge: {e}") from e
    return x


def _ldp(G: np.ndarray, h: np.ndarray, tol: float = 0.0) -> np.ndarray | None:
    """Least-distance programming: ``min ||w||`` s.t. ``G w >= h`` (Lawson & Hanson).

    Solved exactly through one NNLS of the dual; ``None`` if infeasible. Constraints
    with ``h <= tol`` (row-normalised) hold at ``w = 0``; if all do, ``w = 0`` is the
    answer (the dual is degenerate there and is not solved).
    """
    scale = np.linalg.norm(G, axis=1)
    keep = scale > 0
    if np.any(~keep & (h > tol)):
        return None
    G, h = G[keep] / scale[keep, None], h[keep] / scale[keep]
    k = G.shape[1]
    if np.all(h <= tol):
        return np.zeros(k)
    E = np.vstack([G.T, h[None, :]])
    e = np.zeros(k + 1)
    e[-1] = 1.0
    u = _nnls(E, e)
    r = E @ u - e
    if abs(r[-1]) < 1e-14:
        return None
    w = -r[:k] / r[-1]
    if np.any(G @ w < h - max(tol, 1e-9 * np.abs(h).max())):
        return None  # the dual solve lost accuracy: let the caller keep its fallback
    return w


def lexicographic_nnls(
    A: np.ndarray, tau: np.ndarray, R: np.ndarray | None = None, c1: np.ndarray | None = None
):
    """``min ||R c||`` over the minimisers ``c >= 0`` of ``||A c - tau||``.

    Stage 1 is a non-negative least squares (exact active set). Its fitted torque
    ``y = A c1`` is unique (the projection of ``tau`` on a convex cone), so stage 2 is
    ``min ||R c||^2 + ridge ||c||^2`` s.t. ``A c = y``, ``c >= 0``: with ``c = c1 + Z z``
    over the null space ``Z`` of ``A`` it is a least squares with inequality
    constraints, solved exactly as a least-distance program (Lawson & Hanson, ch. 23).

    Args:
        A: (n, p) generator columns.
        tau: (n,) target.
        R: (r, p) penalty rows, or ``None`` for stage 1 only.
        c1: The stage-1 solution, if already computed.

    Returns:
        (p,) coefficients ``c >= 0``.
    """
    if c1 is None:
        c1 = _nnls(A, tau)
    if R is None or not np.any(R):
        return c1
    p = A.shape[1]
    _, sv, Vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-12 * max(sv[0] if len(sv) else 0.0, 1e-300)))
    Z = Vt[rank:].T
    if Z.shape[1] == 0:
        return c1
    M = R
    if np.linalg.matrix_rank(R @ Z) < Z.shape[1]:
        # the penalty does not fix every null direction: a tiny ridge breaks the tie
        M = np.vstack([R, np.sqrt(_RIDGE) * np.eye(p)])
    E = M @ Z
    f = -M @ c1
    Q, Tm = np.linalg.qr(E)
    Tinv = np.linalg.inv(Tm)
    # ||E z - f|| = ||w|| with w = Tm z - Q^T f; constraint c1 + Z z >= 0
    Gz = Z @ Tinv
    h = -c1 - Gz @ (Q.T @ f)
    size = max(float(np.abs(c1).max()), 1e-300)
    w = _ldp(Gz, h, tol=1e-12 * size)
    if w is None:  # numerically infeasible: keep the stage-1 solution
        return c1
    c = c1 + Gz @ (w + Q.T @ f)
    if c.min() < -1e-9 * size:  # lost accuracy: keep the stage-1 solution
        return c1
    return np.maximum(c, 0.0)


def _null_rows(W: np.ndarray) -> np.ndarray:
    """Rows spanning the null space of a wrench map ``W`` (3, p)."""
    _, sv, Vt = np.linalg.svd(W)
    rank = int(np.sum(sv > 1e-12 * sv[0]))
    return Vt[rank:]


def wrench_of(c: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``(lambda_n, lambda_t, lambda_n u)`` [N] from generator coefficients."""
    return W @ c


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class RelaxedSolution:
    """Per-phalanx forces of a relaxed estimator, batched over N samples.

    Attributes:
        forces: (N, m) normal force each phalanx exerts on the object [N], >= 0.
        tangential: (N, m) its tangential force along the segment tangent (toward the
            segment end) [N]; ``|tangential| <= mu forces``.
        location: (N, m) position ``u`` in [0, 1] on the palmar segment; NaN where
            the phalanx carries no force.
        points: (N, m, 3) contact points in the base frame [m] (the anchor where no
            force).
        normals: (N, m, 3) unit palmar normals in the base frame.
        tangents: (N, m, 3) unit segment tangents in the base frame.
        residual: (N, n) ``sum_j J_j^T F_j - tau`` [N m].
        levels: (N, m) relaxation level of each phalanx in the chosen model
            (``""`` where not in the contact set).
    """

    forces: np.ndarray
    tangential: np.ndarray
    location: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    residual: np.ndarray
    levels: np.ndarray


def fit_model(
    cols: SurfaceColumns, s: int, tau: np.ndarray, model, mu: float, limit: float | None = None
):
    """Fit one contact model at sample ``s``.

    Args:
        model: One level (key of :data:`LEVELS`) or ``None`` per phalanx.
        limit: If given, a model whose least residual exceeds it [N m] is returned
            after stage 1 with an infinite penalty (it cannot be selected anyway).

    Returns:
        wrench: (m, 3) ``(lambda_n, lambda_t, lambda_n u)`` per phalanx [N].
        residual: (n,) [N m]; penalty: the stage-2 objective [N^2].
    """
    m = len(model)
    blocks = [(k, *generators(cols, s, k, lv, mu)) for k, lv in enumerate(model) if lv is not None]
    wrench = np.zeros((m, 3))
    if not blocks:
        return wrench, -tau.copy(), 0.0
    A = np.hstack([G for _, G, _ in blocks])
    rows = []
    col = 0
    for k, _G, W in blocks:
        p = W.shape[1]
        # the penalty, plus the combinations of generators that give no wrench at all
        # (two ways to write one force): penalising those only picks one way to write it
        local = np.vstack([penalty_rows(W, cols.anchor[k]), _null_rows(W)])
        block = np.zeros((len(local), A.shape[1]))
        block[:, col : col + p] = local
        rows.append(block)
        col += p
    R = np.vstack(rows)
    c1 = _nnls(A, tau)
    penalty = None
    if limit is not None and np.linalg.norm(A @ c1 - tau) > limit:
        c, penalty = c1, np.inf
    else:
        c = lexicographic_nnls(A, tau, R, c1)
    col = 0
    for k, _G, W in blocks:
        p = W.shape[1]
        wrench[k] = W @ c[col : col + p]
        col += p
    if penalty is None:
        penalty = float(np.sum((R @ c) ** 2))
    return wrench, A @ c - tau, penalty


def assemble(cols: SurfaceColumns, wrench: np.ndarray, residual, levels) -> RelaxedSolution:
    """Per-phalanx results from wrenches (N, m, 3)."""
    lam_n, lam_t, moment = wrench[..., 0], wrench[..., 1], wrench[..., 2]
    tiny = 1e-12 * np.maximum(np.abs(lam_n).max(axis=-1, keepdims=True), 1e-300)
    touching = lam_n > tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(touching, np.clip(moment / lam_n, 0.0, 1.0), np.nan)
    where = np.where(touching, u, cols.anchor[None, :])
    points = cols.a + where[..., None] * (cols.b - cols.a)
    return RelaxedSolution(
        forces=np.where(touching, lam_n, 0.0),
        tangential=np.where(touching, lam_t, 0.0),
        location=u,
        points=points,
        normals=cols.normals,
        tangents=cols.tangents,
        residual=residual,
        levels=levels,
    )
