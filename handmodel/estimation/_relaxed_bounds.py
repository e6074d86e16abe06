"""Private: lower bounds on a candidate contact model's stage-1 residual (numba).

:func:`handmodel.estimation._relaxed_batch.select_sample` skips the fit of a model of
``located`` whose residual is provably above the limit under which a model explains
the sample (by :data:`_MARGIN` ``|tau|``, far above round-off): with fewer generator
columns than torques the distance from ``tau`` to their span, with as many the distance
to the farthest face of their cone. Columns: those of
:func:`handmodel.estimation._relaxed_kernel._generators`.
"""

from __future__ import annotations

import math

import numba as nb

from ._relaxed_algebra import _INLINE

__all__ = ["_MARGIN", "_span_bound"]


#: Margin of :func:`_span_bound`'s test, relative to ``|tau|``: far above round-off.
_MARGIN = 1e-9


#: Largest Frobenius condition number of a square model's generators for which
#: :func:`_span_bound` bounds its residual by the cone's faces (its round-off,
#: ``1e6 x 2.2e-16 |tau|``, stays far below :data:`_MARGIN`).
_CONE_COND = 1e6


@nb.njit(**_INLINE)
def _column(Na, Nb, T, Fx, s, c, k, g, us, mu, v):
    """Generator ``g`` of level ``c`` at phalanx ``k`` into ``v`` (the columns of
    :func:`handmodel.estimation._relaxed_kernel._generators`)."""
    for i in range(v.shape[0]):
        if c == 1:
            x = Fx[s, i, k]
        elif c == 2:
            ns = (1.0 - us) * Na[s, i, k] + us * Nb[s, i, k]
            x = ns + mu * T[s, i, k] if g == 0 else ns - mu * T[s, i, k]
        elif c == 3:
            x = Na[s, i, k] if g == 0 else Nb[s, i, k]
        else:
            x = Na[s, i, k] if g < 2 else Nb[s, i, k]
            x += mu * T[s, i, k] if g % 2 == 0 else -mu * T[s, i, k]
        v[i] = x


@nb.njit(**_INLINE)
def _cone_bound(Na, Nb, T, Fx, s, tau, codes, anchor, mu, C, W, v):
    """Distance from ``tau`` to the farthest half-space of the cone of a model with as
    many generators as torques, ``{x : G^-1 x >= 0}``: a lower bound on its stage-1
    residual (the distance to the cone), or ``-1`` where ``G`` is singular or its
    condition number exceeds :data:`_CONE_COND`."""
    n = tau.shape[0]
    r = 0
    for k in range(codes.shape[0]):
        c = codes[k]
        if c == 0:
            continue
        for g in range(1 if c == 1 else (4 if c == 4 else 2)):
            _column(Na, Nb, T, Fx, s, c, k, g, anchor[k], mu, v)
            for i in range(n):
                C[r, i] = v[i]  # C = G^T
            r += 1
    fro = 0.0
    for a in range(n):
        for i in range(n):
            fro += C[a, i] * C[a, i]
            W[a, i] = 1.0 if a == i else 0.0
    # Gauss-Jordan with partial pivoting: W = C^-1 (C is overwritten)
    for col in range(n):
        piv, best = col, abs(C[col, col])
        for a in range(col + 1, n):
            if abs(C[a, col]) > best:
                piv, best = a, abs(C[a, col])
        if best == 0.0:
            return -1.0
        if piv != col:
            for i in range(n):
                C[col, i], C[piv, i] = C[piv, i], C[col, i]
                W[col, i], W[piv, i] = W[piv, i], W[col, i]
        d = C[col, col]
        for i in range(n):
            C[col, i] /= d
            W[col, i] /= d
        for a in range(n):
            if a != col and C[a, col] != 0.0:
                e = C[a, col]
                for i in range(n):
                    C[a, i] -= e * C[col, i]
                    W[a, i] -= e * W[col, i]
    wf = 0.0
    for a in range(n):
        for i in range(n):
            wf += W[a, i] * W[a, i]
    if not math.sqrt(fro * wf) <= _CONE_COND:
        return -1.0
    # G^-1 = (C^-1)^T: its row j, the inward normal of face j, is W's column j
    out = 0.0
    for j in range(n):
        cj, nj = 0.0, 0.0
        for i in range(n):
            cj += W[i, j] * tau[i]
            nj += W[i, j] * W[i, j]
        if cj < 0.0:
            out = max(out, -cj / math.sqrt(nj))
    return out


@nb.njit(**_INLINE)
def _span_bound(Na, Nb, T, Fx, s, tau, codes, anchor, mu, Q, v, W):
    """A lower bound on model ``codes``'s stage-1 residual (else ``-1``): with fewer
    generator columns than torques, the distance from ``tau`` to their span (a column
    is dropped as dependent by the rule of the NNLS's least squares,
    :func:`handmodel.estimation._relaxed_algebra._lsq`, so the bound holds for the
    residual that NNLS computes); with as many, the distance to the farthest face of
    their cone (:func:`_cone_bound`, where they are well conditioned); with more,
    none."""
    n, m = tau.shape[0], codes.shape[0]
    p = 0
    for k in range(m):
        c = codes[k]
        p += 0 if c == 0 else (1 if c == 1 else (4 if c == 4 else 2))
    if p > n:
        return -1.0
    if p == n:
        return _cone_bound(Na, Nb, T, Fx, s, tau, codes, anchor, mu, Q, W, v)
    k_ = 0
    for k in range(m):
        c = codes[k]
        if c == 0:
            continue
        for g in range(1 if c == 1 else (4 if c == 4 else 2)):
            _column(Na, Nb, T, Fx, s, c, k, g, anchor[k], mu, v)
            cn = 0.0
            for i in range(n):
                cn += v[i] * v[i]
            cn = math.sqrt(cn)
            for _ in range(2):
                for j in range(k_):
                    d = 0.0
                    for i in range(n):
                        d += Q[j, i] * v[i]
                    for i in range(n):
                        v[i] -= d * Q[j, i]
            nrm = 0.0
            for i in range(n):
                nrm += v[i] * v[i]
            nrm = math.sqrt(nrm)
            if nrm > 1e-12 * cn:
                for i in range(n):
                    Q[k_, i] = v[i] / nrm
                k_ += 1
    for i in range(n):
        v[i] = tau[i]
    for _ in range(2):
        for j in range(k_):
            d = 0.0
            for i in range(n):
                d += Q[j, i] * v[i]
            for i in range(n):
                v[i] -= d * Q[j, i]
    out = 0.0
    for i in range(n):
        out += v[i] * v[i]
    return math.sqrt(out)
