"""Private: the small dense algebra of the compiled relaxed solver (numba).

Loops on preallocated arrays for the tiny problems of
:mod:`handmodel.estimation._relaxed_kernel`: Gram-Schmidt (applied twice) for least
squares and ranks, Lawson and Hanson's NNLS, and the least-distance program through
the NNLS of its dual (Lawson and Hanson, ch. 23), with the tolerances and fallbacks of
the reference path (:mod:`handmodel.estimation.relaxed`).
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}
#: Small helpers compiled into their callers: every array an outer call forwards costs
#: two reference-count updates per call, which dominate problems this small.
_INLINE: dict[str, Any] = {**_JIT, "inline": "always"}
_EPS = 2.220446049250313e-16


# ---------------------------------------------------------------------- small algebra
@nb.njit(**_JIT)
def _orthonormalise(v, basis, k, length):
    """Remove from ``v`` its components on ``basis[:k]`` (twice); return its norm."""
    for _ in range(2):
        for i in range(k):
            d = 0.0
            for t in range(length):
                d += basis[i, t] * v[t]
            for t in range(length):
                v[t] -= d * basis[i, t]
    s = 0.0
    for t in range(length):
        s += v[t] * v[t]
    return math.sqrt(s)


@nb.njit(**_INLINE)
def _lsq(A, m, cols, k, b, out, Q, R, v):
    """``out[:k]`` = least squares of ``A[:m, cols[:k]] s = b`` (Gram-Schmidt QR, twice);
    a column dependent on the previous ones (to 1e-12 of its norm) gets 0."""
    for j in range(k):
        c = cols[j]
        cn = 0.0
        for t in range(m):
            v[t] = A[t, c]
            cn += v[t] * v[t]
        cn = math.sqrt(cn)
        for i in range(j):
            R[i, j] = 0.0
        for _ in range(2):
            for i in range(j):
                d = 0.0
                for t in range(m):
                    d += Q[i, t] * v[t]
                R[i, j] += d
                for t in range(m):
                    v[t] -= d * Q[i, t]
        nrm = 0.0
        for t in range(m):
            nrm += v[t] * v[t]
        nrm = math.sqrt(nrm)
        if nrm > 1e-12 * cn:
            R[j, j] = nrm
            for t in range(m):
                Q[j, t] = v[t] / nrm
        else:
            R[j, j] = 0.0
            for t in range(m):
                Q[j, t] = 0.0
    for i in range(k - 1, -1, -1):
        if R[i, i] == 0.0:
            out[i] = 0.0
            continue
        d = 0.0
        for t in range(m):
            d += Q[i, t] * b[t]
        for j in range(i + 1, k):
            d -= R[i, j] * out[j]
        out[i] = d / R[i, i]


@nb.njit(**_JIT)
def _nnls_tol(A, m, n):
    """Lawson and Hanson's tolerance on the dual of ``A[:m, :n]``."""
    norm1 = 0.0
    for j in range(n):
        cs = 0.0
        for t in range(m):
            cs += abs(A[t, j])
        norm1 = max(norm1, cs)
    return 10.0 * _EPS * norm1 * max(m, n)


@nb.njit(**_JIT)
def _nnls_warm(A, m, n, b, x, ws, start):
    """Try the passive set ``start[:n]`` for the NNLS of :func:`_nnls`: the least squares
    on it, then Lawson and Hanson's own termination test, checked explicitly (every
    passive coefficient > 0, every other dual component <= their tolerance: the KKT
    conditions of the problem). ``True``: it holds and ``x`` is the solution (``ws``'s
    passive set is ``start``); ``False``: ``x`` is not set, solve cold."""
    passive, cols, Q, R, v, resid = ws[0], ws[3], ws[4], ws[5], ws[6], ws[7]
    tol = _nnls_tol(A, m, n)
    k = 0
    for j in range(n):
        passive[j] = start[j]
        x[j] = 0.0
        if start[j]:
            cols[k] = j
            k += 1
    if k > 0:
        _lsq(A, m, cols, k, b, v, Q, R, resid)
        for i in range(k):
            if not v[i] > 0.0:  # also a dependent column (its coefficient set to 0)
                return False
        for i in range(k):
            x[cols[i]] = v[i]
    for t in range(m):
        r = b[t]
        for j in range(n):
            r -= A[t, j] * x[j]
        resid[t] = r
    for j in range(n):
        if not passive[j]:
            d = 0.0
            for t in range(m):
                d += A[t, j] * resid[t]
            if d > tol:
                return False
    return True


@nb.njit(**_JIT)
def _nnls(A, m, n, b, x, maxiter, ws):
    """Lawson-Hanson NNLS of ``A[:m, :n] x = b[:m]``, ``x[:n] >= 0``; ``False`` if it
    does not converge within ``maxiter`` inner iterations. On return ``ws[0][:n]``
    holds the final passive set."""
    passive, w, s, cols, Q, R, v, resid = ws
    tol = _nnls_tol(A, m, n)
    for j in range(n):
        x[j] = 0.0
        passive[j] = False
    it = 0
    for _outer in range(3 * n + maxiter):
        for t in range(m):
            r = b[t]
            for j in range(n):
                r -= A[t, j] * x[j]
            resid[t] = r
        for j in range(n):
            d = 0.0
            for t in range(m):
                d += A[t, j] * resid[t]
            w[j] = d
        added = False
        while True:
            jmax, wmax = -1, tol
            for j in range(n):
                if not passive[j] and w[j] > wmax:
                    jmax, wmax = j, w[j]
            if jmax < 0:
                break
            passive[jmax] = True
            k = 0
            for j in range(n):
                if passive[j]:
                    cols[k] = j
                    k += 1
            _lsq(A, m, cols, k, b, v, Q, R, resid)
            for j in range(n):
                s[j] = 0.0
            for i in range(k):
                s[cols[i]] = v[i]
            if s[jmax] > 0.0:
                added = True
                break
            passive[jmax] = False  # round-off: this column does not help; try another
            w[jmax] = 0.0
        if not added:
            return True
        while True:
            ok = True
            for j in range(n):
                if passive[j] and s[j] <= 0.0:
                    ok = False
            if ok:
                break
            it += 1
            if it > maxiter:
                return False
            alpha, jmin = 2.0, -1
            for j in range(n):
                if passive[j] and s[j] <= 0.0:
                    a = x[j] / (x[j] - s[j])
                    if a < alpha:
                        alpha, jmin = a, j
            for j in range(n):
                x[j] += alpha * (s[j] - x[j])
                if passive[j] and (x[j] <= tol or j == jmin):  # the blocking one leaves
                    passive[j] = False
                    x[j] = 0.0
            k = 0
            for j in range(n):
                if passive[j]:
                    cols[k] = j
                    k += 1
            _lsq(A, m, cols, k, b, v, Q, R, resid)
            for j in range(n):
                s[j] = 0.0
            for i in range(k):
                s[cols[i]] = v[i]
        for j in range(n):
            x[j] = s[j]
    return False


@nb.njit(**_JIT)
def _ldp(G, p, d, h, tol, w, ws, E, e, u, keep):
    """``min ||w||`` s.t. ``G[:p, :d] w >= h`` through the NNLS of its dual
    (:func:`handmodel.estimation.relaxed._ldp`, normalising ``G`` and ``h`` in place);
    ``0`` solved, ``1`` infeasible or inaccurate, ``2`` not converged."""
    k = 0
    hmax = 0.0
    for i in range(p):
        s = 0.0
        for t in range(d):
            s += G[i, t] * G[i, t]
        s = math.sqrt(s)
        if s > 0.0:
            keep[k] = i
            for t in range(d):
                G[i, t] /= s
            h[i] /= s
            hmax = max(hmax, abs(h[i]))
            k += 1
        elif h[i] > tol:
            return 1
    for t in range(d):
        w[t] = 0.0
    allbelow = True
    for j in range(k):
        if h[keep[j]] > tol:
            allbelow = False
    if allbelow:
        return 0
    for j in range(k):
        i = keep[j]
        for t in range(d):
            E[t, j] = G[i, t]
        E[d, j] = h[i]
    for t in range(d):
        e[t] = 0.0
    e[d] = 1.0
    if not _nnls(E, d + 1, k, e, u, 50 * max(k, 1), ws):
        return 2
    r_last = -1.0
    for j in range(k):
        r_last += E[d, j] * u[j]
    if abs(r_last) < 1e-14:
        return 1
    for t in range(d):
        r = 0.0
        for j in range(k):
            r += E[t, j] * u[j]
        w[t] = -r / r_last
    slack = max(tol, 1e-9 * hmax)
    for j in range(k):
        i = keep[j]
        gw = 0.0
        for t in range(d):
            gw += G[i, t] * w[t]
        if gw < h[i] - slack:
            return 1
    return 0


@nb.njit(**_JIT)
def _rank_rows(A, nrows, length, tol_rel, basis, v):
    """Orthonormal basis of the rows of ``A[:nrows, :length]`` in ``basis``; its rank,
    rows whose remainder is below ``tol_rel`` of the largest row norm dropped."""
    big = 0.0
    for i in range(nrows):
        s = 0.0
        for t in range(length):
            s += A[i, t] * A[i, t]
        big = max(big, math.sqrt(s))
    k = 0
    if big == 0.0:
        return 0
    for i in range(nrows):
        for t in range(length):
            v[t] = A[i, t]
        nrm = _orthonormalise(v, basis, k, length)
        if nrm > tol_rel * big:
            for t in range(length):
                basis[k, t] = v[t] / nrm
            k += 1
    return k
