"""Private: one sample at a joint stop solved in compiled code (numba), as :mod:`.stops`.

:func:`stop_sample` repeats :func:`handmodel.estimation.stops.solve_at_stops` for one
sample of a finger with ``n <= 3`` coordinates and a square contact map ``A`` [m]:

* the augmented map ``M = [A, C]`` (``C`` the column ``code_i e_i`` of each coordinate
  ``i`` at a stop, ``code`` the :func:`~handmodel.estimation.stops.at_limit` code) and
  the non-negative least squares ``min |M x - tau|, x >= 0`` by the active-set steps of
  scipy's NNLS (Lawson and Hanson) in the same order, with the same index bookkeeping,
  so that where the solution is not unique the same one is picked; the least squares on
  each passive set by a QR factorisation (modified Gram-Schmidt, twice);
* the least and greatest force of each phalanx over ``{x >= 0 : M x = M x*}`` (the two
  linear programmes of the NumPy path) exactly, by :mod:`._stop_bounds`: from the bases
  that proved the previous sample's bounds (a warm-start row kept by the caller, checked
  by the optimality conditions) or, when they no longer prove them, by enumerating the
  basic solutions and the extreme rays of the recession cone.

Every decision (a dual sign, an argmax, a step length, the independence of a column,
the feasibility of a basic solution, the gap ``upper - lower`` against its tolerance)
is taken only with a margin of :data:`AMB` relative to its scale (round-off is about
1e-16 of it): closer calls return :data:`FALLBACK`, and the caller redoes the sample by
the NumPy path, so that both paths always agree. Units: torques [N m], forces [N].

numba's disk cache of :mod:`._paper_kernel` holds these functions compiled into its
own and is keyed by that file alone: after editing this one (or :mod:`._stop_bounds`),
delete the ``*.nbi`` and ``*.nbc`` files of ``_paper_kernel`` in ``__pycache__`` (an
installed release has both files new).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._jit import JIT
from ._stop_bounds import (
    AMB,
    BOUNDS_F,
    BOUNDS_I,
    FALLBACK,
    SOLVED,
    WARM_W,
    bounds_all,
    bounds_warm,
)
from ._stop_bounds import FEAS as FEAS  # the bounds' names, re-exported from their former home
from ._stop_bounds import FEAS_AMB as FEAS_AMB
from ._stop_bounds import _bounds as _bounds
from ._stop_bounds import _solve_basis as _solve_basis

_JIT = JIT

#: ``upper - lower <= RTOL max(1, upper)``: determined (``solve_at_stops``'s ``rtol``).
RTOL = 1e-9
#: Scratch lengths (floats, integers) of :func:`_nnls_ws` and :func:`stop_sample` (its
#: own 33 floats and 3 integers, then the larger of the NNLS's and the bounds').
NNLS_F, NNLS_I = 33, 6
STOP_F, STOP_I = 33 + max(NNLS_F, BOUNDS_F), 3 + max(NNLS_I, BOUNDS_I)

__all__ = ["AMB", "FALLBACK", "JIT", "SOLVED", "WARM_W", "stop_sample"]


@nb.njit(**_JIT)
def _ls(M, n, idx, k, b, z, Q, R):
    """Least squares of ``b`` on columns ``idx[:k]`` of ``M`` into ``z[:k]`` (False:
    rank deficient); ``Q``, ``R`` (3, 3) scratch."""
    R[:, :] = 0.0
    for c in range(k):
        j = idx[c]
        for i in range(n):
            Q[i, c] = M[i, j]
        for _ in range(2):
            for p in range(c):
                d = 0.0
                for i in range(n):
                    d += Q[i, p] * Q[i, c]
                R[p, c] += d
                for i in range(n):
                    Q[i, c] -= d * Q[i, p]
        nrm = 0.0
        for i in range(n):
            nrm += Q[i, c] * Q[i, c]
        nrm = math.sqrt(nrm)
        if not nrm > 0:
            return False
        R[c, c] = nrm
        for i in range(n):
            Q[i, c] /= nrm
    for c in range(k - 1, -1, -1):
        acc = 0.0
        for i in range(n):
            acc += Q[i, c] * b[i]
        for p in range(c + 1, k):
            acc -= R[c, p] * z[p]
        z[c] = acc / R[c, c]
    return True


@nb.njit(**_JIT)
def _orth(M, n, j, Q, k, v):
    """Norms of the projection of column ``j`` on ``Q[:, :k]`` and of its remainder
    (``v`` (3,) scratch)."""
    for i in range(n):
        v[i] = M[i, j]
    u2 = 0.0
    for _ in range(2):
        for p in range(k):
            d = 0.0
            for i in range(n):
                d += Q[i, p] * v[i]
            for i in range(n):
                v[i] -= d * Q[i, p]
    o2 = 0.0
    tot = 0.0
    for i in range(n):
        o2 += v[i] * v[i]
        tot += M[i, j] * M[i, j]
    u2 = tot - o2
    return math.sqrt(max(u2, 0.0)), math.sqrt(o2)


@nb.njit(**_JIT)
def _nnls(M, n, nv, b, x):
    """:func:`_nnls_ws` with its own scratch."""
    return _nnls_ws(M, n, nv, b, x, np.empty(NNLS_F), np.empty(NNLS_I, np.int64))


@nb.njit(**_JIT)
def _nnls_ws(M, n, nv, b, x, wf, wi):
    """scipy's NNLS steps on ``M`` (n, nv), ``b`` (n,) into ``x`` (nv,); FALLBACK on a
    close call or on running out of iterations (scipy raises there). ``wf``, ``wi``:
    scratch of :data:`NNLS_F` floats and :data:`NNLS_I` integers."""
    idx = wi[:6]
    for j in range(nv):
        idx[j] = j
    wf[:NNLS_F] = 0.0
    w, z, r, vs = wf[:6], wf[6:9], wf[9:12], wf[12:15]
    Q, R = wf[15:24].reshape((3, 3)), wf[24:33].reshape((3, 3))
    x[:nv] = 0.0
    cmax = 0.0
    for j in range(nv):
        c = 0.0
        for i in range(n):
            c += M[i, j] * M[i, j]
        cmax = max(cmax, math.sqrt(c))
    indz = 0
    it = 0
    maxit = 3 * nv
    while indz < n:
        rn = 0.0
        xs = 0.0
        for i in range(n):
            acc = b[i]
            for j in range(nv):
                acc -= M[i, j] * x[j]
            r[i] = acc
            rn += b[i] * b[i]
        for j in range(nv):
            xs += abs(x[j])
        wscale = cmax * (math.sqrt(rn) + cmax * xs)
        # Q, R hold the factors of the passive set idx[:indz]: its last least squares
        # the duals of the columns that are independent of the passive set (scipy tries
        # dependent ones and rejects them: they never enter, whatever their dual's sign)
        wmax = 0.0
        izmax = -1
        for kk in range(indz, nv):
            j = idx[kk]
            acc = 0.0
            for i in range(n):
                acc += M[i, j] * r[i]
            u, o = _orth(M, n, j, Q, indz, vs)
            rel = o / max(u, o)
            if rel <= 1e-13:
                acc = 0.0
            elif abs(acc) <= AMB * wscale or (rel < 1e-9 and acc > -AMB * wscale):
                return FALLBACK
            w[j] = acc
            if acc > wmax:
                wmax = acc
                izmax = kk
        if izmax < 0:
            return SOLVED
        for kk in range(indz, nv):  # a near tie for the largest
            if kk != izmax and w[idx[kk]] > 0 and wmax - w[idx[kk]] <= AMB * wscale:
                return FALLBACK
        j = idx[izmax]
        idx[izmax] = idx[indz]
        idx[indz] = j
        indz += 1
        w[j] = 0.0
        if not _ls(M, n, idx, indz, b, z, Q, R):
            return FALLBACK
        while True:
            it += 1
            if it >= maxit:
                return FALLBACK
            zs = 0.0
            for ip in range(indz):
                zs = max(zs, abs(z[ip]))
            alpha = 2.0
            jj = -1
            for ip in range(indz):
                if abs(z[ip]) <= AMB * zs:
                    return FALLBACK
                k = idx[ip]
                if z[ip] <= 0.0:
                    T = -x[k] / (z[ip] - x[k])
                    if alpha != 2.0 and abs(alpha - T) <= AMB * max(alpha, T):
                        return FALLBACK
                    if alpha > T:
                        alpha = T
                        jj = ip
            if alpha == 2.0:
                break
            xmax = 0.0
            for ip in range(indz):
                k = idx[ip]
                x[k] = x[k] + alpha * (z[ip] - x[k])
                xmax = max(xmax, abs(x[k]))
            i = idx[jj]
            while True:
                x[i] = 0.0
                for q in range(jj + 1, indz):
                    idx[q - 1] = idx[q]
                indz -= 1
                idx[indz] = i
                if indz == 0:
                    return FALLBACK
                found = -1
                for q in range(indz):
                    v = x[idx[q]]
                    if v <= 0.0:
                        found = q
                        break
                    if v <= AMB * xmax:
                        return FALLBACK
                if found < 0:
                    break
                jj = found
                i = idx[jj]
            if not _ls(M, n, idx, indz, b, z, Q, R):
                return FALLBACK
        for ip in range(indz):
            x[idx[ip]] = z[ip]
    return SOLVED


@nb.njit(**_JIT)
def stop_sample(A, n, tau, at, x_out, reaction, resid, lower, upper, det, wf, wi, warm):
    """The sample at a stop (``at`` its (n,) codes, ``tau`` (n,) [N m], ``A`` its n x n
    map row-major [m]) into ``x_out`` (forces [N]), ``reaction`` [N m], ``resid``
    [N m], ``lower``, ``upper`` [N] and ``det`` (each (n,)); SOLVED or FALLBACK.
    ``wf``, ``wi``: scratch of :data:`STOP_F` floats and :data:`STOP_I` integers (a
    step allocates nothing). ``warm``: the finger's warm-start row (:data:`WARM_W`
    integers, kept from sample to sample; ``warm[0] = -1``: bounds by enumeration
    only), which changes no result beyond round-off, only how fast it comes."""
    wf[:STOP_F] = 0.0
    M = wf[:18].reshape((3, 6))
    x, fit, lo, hi = wf[18:24], wf[24:27], wf[27:30], wf[30:33]
    unb = wi[:3]
    ws_f, ws_i = wf[33:STOP_F], wi[3:STOP_I]
    for i in range(n):
        for j in range(n):
            M[i, j] = A[i * n + j]
    nv = n
    for i in range(n):
        if at[i] != 0:
            M[i, nv] = at[i]  # the column of rho = -code x >= 0 (lower), <= 0 (upper)
            nv += 1
    if _nnls_ws(M, n, nv, tau, x, ws_f, ws_i) != SOLVED:
        return FALLBACK
    c = n
    for i in range(n):
        x_out[i] = x[i]
        reaction[i] = 0.0
        if at[i] != 0:
            reaction[i] = -at[i] * x[c]
            c += 1
    k = 0.0
    for i in range(n):
        acc = 0.0
        racc = 0.0
        for j in range(nv):
            acc += M[i, j] * x[j]
        for j in range(n):
            racc += A[i * n + j] * x[j]
        resid[i] = racc - reaction[i] - tau[i]
        fit[i] = acc
        k = max(k, abs(acc))
    if k == 0.0:
        k = 1.0
    for i in range(n):
        fit[i] /= k
    if not _bounds_of(M, n, nv, fit, lo, hi, unb, ws_f, ws_i, at, warm):
        return FALLBACK
    for j in range(n):
        if unb[j]:
            lower[j], upper[j], det[j] = lo[j] * k, np.inf, False
            continue
        lower[j] = min(lo[j] * k, x[j])
        upper[j] = max(hi[j] * k, x[j])
        gap = (upper[j] - lower[j]) / max(1.0, upper[j])
        if 1e-11 < gap <= 1e-7:
            return FALLBACK
        det[j] = gap <= RTOL
    return SOLVED


@nb.njit(**_JIT)
def _bounds_of(M, n, nv, b, lo, hi, unb, wf, wi, at, warm):
    """The force bounds (:mod:`._stop_bounds`) from the warm-start row when its records
    were made for these stop codes and still prove them, else by enumeration (which
    records anew); whether solved."""
    off = warm[0] < 0
    if warm[0] == 1:
        same = True
        for i in range(n):
            same = same and warm[1 + i] == at[i]
        if same and bounds_warm(M, n, nv, b, lo, hi, unb, wf, wi, warm) == SOLVED:
            return True
    if bounds_all(M, n, nv, b, lo, hi, unb, wf, wi, warm) != SOLVED:
        warm[0] = -1 if off else 0
        return False
    if off:
        warm[0] = -1
    for i in range(n):
        warm[1 + i] = at[i]
    return True
