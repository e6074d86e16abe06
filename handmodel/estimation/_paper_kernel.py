"""Private: the compiled (numba) kernel of the fused ``"paper"`` estimate.

Imported only by :mod:`handmodel.estimation.fused` when numba is installed; every
function mirrors, operation for operation, the NumPy path it replaces (the compiled
planar chain's features and coefficient products, the elastic fields, ``tau``, the
closed-form condition numbers of :mod:`handmodel._linalg`, triangular substitution,
limits and flags), so that both agree to round-off. Arrays and units: see
:mod:`handmodel.estimation.fused`.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

#: Elastic field kinds understood by the kernel.
ELASTIC_NONE, ELASTIC_LIGAMENT, ELASTIC_LINEAR, ELASTIC_GIVEN = 0, 1, 2, 3

#: Samples per parallel block (scratch buffers are allocated once per block).
BLOCK = 512

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}


@nb.njit(**_JIT)
def _nonneg(x: float) -> float:
    """``np.maximum(x, 0.0)`` (NaN propagates)."""
    return 0.0 if x < 0.0 else x


@nb.njit(**_JIT)
def _top_of_complement(b00, b11, b22, b01, b02, b12, lam3):
    """:func:`handmodel._linalg._top_of_complement` for one matrix."""
    m00, m11, m22 = b00 - lam3, b11 - lam3, b22 - lam3
    x0, y0, z0 = b01 * b12 - b02 * m11, b02 * b01 - m00 * b12, m00 * m11 - b01 * b01
    x1, y1, z1 = b01 * m22 - b02 * b12, b02 * b02 - m00 * m22, m00 * b12 - b01 * b02
    x2, y2, z2 = m11 * m22 - b12 * b12, b12 * b02 - b01 * m22, b01 * b12 - m11 * b02
    s = math.copysign(1.0, x0 * x1 + y0 * y1 + z0 * z1)
    x0, y0, z0 = x0 + s * x1, y0 + s * y1, z0 + s * z1
    s = math.copysign(1.0, x0 * x2 + y0 * y2 + z0 * z2)
    x0, y0, z0 = x0 + s * x2, y0 + s * y2, z0 + s * z2
    inv = 1.0 / math.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
    ex, ey, ez = x0 * inv, y0 * inv, z0 * inv
    sg = math.copysign(1.0, ez)
    a = -1.0 / (sg + ez)
    b = ex * ey * a
    ux, uy, uz = 1.0 + sg * ex * ex * a, sg * b, -sg * ex
    wx, wy, wz = b, sg + ey * ey * a, -ey
    bux = b00 * ux + b01 * uy + b02 * uz
    buy = b01 * ux + b11 * uy + b12 * uz
    buz = b02 * ux + b12 * uy + b22 * uz
    bwx = b00 * wx + b01 * wy + b02 * wz
    bwy = b01 * wx + b11 * wy + b12 * wz
    bwz = b02 * wx + b12 * wy + b22 * wz
    a = ux * bux + uy * buy + uz * buz
    b = ux * bwx + uy * bwy + uz * bwz
    c = wx * bwx + wy * bwy + wz * bwz
    h = 0.5 * (a - c)
    return 0.5 * (a + c) + math.sqrt(h * h + b * b)


@nb.njit(**_JIT)
def _lambda_max_sym3(b00, b11, b22, b01, b02, b12):
    """:func:`handmodel._linalg._lambda_max_sym3` for one matrix."""
    q = (b00 + b11 + b22) * (1.0 / 3.0)
    d0, d1, d2 = b00 - q, b11 - q, b22 - q
    off = b01 * b01 + b02 * b02 + b12 * b12
    p = math.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) * (1.0 / 6.0))
    if p > 0:
        det = (
            d0 * (d1 * d2 - b12 * b12)
            - b01 * (b01 * d2 - b12 * b02)
            + b02 * (b01 * b12 - d1 * b02)
        )
        r = det * (0.5 / (p * p * p))
        if r < -1.0:
            r = -1.0
        elif r > 1.0:
            r = 1.0
    else:
        r = 1.0
    phi = math.acos(r) * (1.0 / 3.0)
    lam = q + 2.0 * p * math.cos(phi)
    if r < 0:
        lam3 = q + 2.0 * p * math.cos(phi + 2.0 * np.pi / 3.0)
        top = _top_of_complement(b00, b11, b22, b01, b02, b12, lam3)
        if math.isfinite(top):
            lam = top
    return lam


@nb.njit(**_JIT)
def _gram_top(a):
    """Largest eigenvalue of ``M^T M``, M given by its 9 entries ``a[3 i + j]``."""
    return _lambda_max_sym3(
        a[0] * a[0] + a[3] * a[3] + a[6] * a[6],
        a[1] * a[1] + a[4] * a[4] + a[7] * a[7],
        a[2] * a[2] + a[5] * a[5] + a[8] * a[8],
        a[0] * a[1] + a[3] * a[4] + a[6] * a[7],
        a[0] * a[2] + a[3] * a[5] + a[6] * a[8],
        a[1] * a[2] + a[4] * a[5] + a[7] * a[8],
    )


@nb.njit(**_JIT)
def _inverse_upper3(u, out):
    """Entries of the inverse of an upper triangular 3 x 3 matrix (9 entries)."""
    i00, i11, i22 = 1.0 / u[0], 1.0 / u[4], 1.0 / u[8]
    i12 = -u[5] * i22 * i11
    i01 = -u[1] * i11 * i00
    i02 = -(u[1] * i12 + u[2] * i22) * i00
    out[0], out[1], out[2] = i00, i01, i02
    out[3], out[4], out[5] = 0.0, i11, i12
    out[6], out[7], out[8] = 0.0, 0.0, i22


@nb.njit(**_JIT)
def _condition3(A, upper, a, t, inv):
    """:func:`handmodel._linalg._condition3` for one exactly triangular matrix."""
    scale = 0.0
    for i in range(3):
        for j in range(3):
            v = abs(A[i, j])
            if v > scale:
                scale = v
    inv_scale = 1.0 / scale if scale > 0 else 1.0
    for i in range(3):
        for j in range(3):
            a[3 * i + j] = A[i, j] * inv_scale
    singular = A[0, 0] == 0 or A[1, 1] == 0 or A[2, 2] == 0
    if upper:
        _inverse_upper3(a, inv)
    else:  # inv(L) = inv(L^T)^T
        for i in range(3):
            for j in range(3):
                t[3 * i + j] = a[3 * j + i]
        _inverse_upper3(t, a)
        for i in range(3):
            for j in range(3):
                inv[3 * i + j] = a[3 * j + i]
        for i in range(3):
            for j in range(3):
                a[3 * i + j] = A[i, j] * inv_scale
    la = _gram_top(a)
    li = _gram_top(inv)
    cond = math.sqrt(_nonneg(la) * _nonneg(li))
    if singular or not math.isfinite(cond):
        return np.inf
    return cond if cond > 1.0 else 1.0


@nb.njit(**_JIT)
def _condition2(A):
    """:func:`handmodel._linalg._condition2` for one matrix."""
    scale = max(max(abs(A[0, 0]), abs(A[0, 1])), max(abs(A[1, 0]), abs(A[1, 1])))
    if not scale > 0:
        scale = 1.0
    a, b, c, d = A[0, 0] / scale, A[0, 1] / scale, A[1, 0] / scale, A[1, 1] / scale
    s1 = 0.5 * (math.sqrt((a + d) ** 2 + (c - b) ** 2) + math.sqrt((a - d) ** 2 + (b + c) ** 2))
    det = a * d - b * c
    if det == 0:
        return np.inf
    cond = s1 * s1 / abs(det)
    return cond if cond > 1.0 else 1.0


@nb.njit(**_JIT)
def _condition(A, n, upper, a, t, inv):
    """Closed-form 2-norm condition number (n <= 3); NaN: to be computed afterwards."""
    if n == 1:
        return 1.0 if A[0, 0] != 0 else np.inf
    if n == 2:
        return _condition2(A)
    if n == 3:
        return _condition3(A, upper, a, t, inv)
    return np.nan


@nb.njit(parallel=True, **_JIT)
def paper_batch(
    q,
    f,
    g,
    E_in,
    inc,
    steps,
    colptr,
    rows,
    vals,
    m,
    gcomp,
    ekind,
    e1,
    e2,
    e3,
    e4,
    ks,
    r,
    St,
    c0,
    lo,
    hi,
    upper,
    max_cond,
    clip_tol,
    out_forces,
    out_raw,
    out_tau,
    out_resid,
    out_cond,
    out_points,
    out_dirs,
    out_clipped,
    out_flags,
    out_A,
):
    """The ``"paper"`` estimate of N samples, fused (see :mod:`.fused` for the layout).

    ``out_flags[s]``: bit 0 ill-conditioned, 1 out of limits, 2 valid, 3 exactly
    singular or non-finite solve (the caller redoes that sample through the NumPy
    path); ``out_clipped[s, j]``: ``raw_j < -clip_tol``.
    """
    N, n = q.shape
    L = steps.shape[0]
    K = 1 + 2 * L
    nm = n * m
    ncol = len(colptr) - 1
    nI = inc.shape[0]
    nj = St.shape[1]
    store_A = out_A.shape[0] > 0
    nblk = (N + BLOCK - 1) // BLOCK
    for blk in nb.prange(nblk):
        F = np.empty(K)
        ci = np.empty(max(nI, 1))
        si = np.empty(max(nI, 1))
        b = np.empty(ncol)
        A = np.empty((n, m))
        x = np.empty(m)
        G = np.zeros(n)
        E = np.zeros(n)
        a9 = np.empty(9)
        t9 = np.empty(9)
        i9 = np.empty(9)
        cos_beta = np.cos(e2)
        sin_beta = np.sin(e2)
        s_end = min(N, (blk + 1) * BLOCK)
        for s in range(blk * BLOCK, s_end):
            # features [1, cos(phi), sin(phi)] by angle addition over the increments
            F[0] = 1.0
            for k in range(nI):
                acc = 0.0
                for j in range(n):
                    acc += inc[k, j] * q[s, j]
                ci[k] = math.cos(acc)
                si[k] = math.sin(acc)
            for st in range(L):
                lvl, p, k = steps[st, 0], steps[st, 1], steps[st, 2]
                if p == 0:
                    F[lvl] = ci[k]
                    F[L + lvl] = si[k]
                else:
                    cp, sp = F[p], F[L + p]
                    F[lvl] = cp * ci[k] - sp * si[k]
                    F[L + lvl] = sp * ci[k] + cp * si[k]
            # every output column: a sparse dot product with the features
            for j in range(ncol):
                acc = 0.0
                for t in range(colptr[j], colptr[j + 1]):
                    acc += vals[t] * F[rows[t]]
                b[j] = acc
            for i in range(n):
                for k in range(m):
                    j = i * m + k
                    A[i, k] = b[j] * b[2 * nm + j] + b[nm + j] * b[3 * nm + j]
            col = 4 * nm
            for k in range(m):
                for c in range(3):
                    out_points[s, k, c] = b[col + 3 * k + c]
                    out_dirs[s, k, c] = b[col + 3 * m + 3 * k + c]
            col += 6 * m
            if gcomp == 1:
                for i in range(n):
                    G[i] = b[col + i]
            elif gcomp == 3:
                for i in range(n):
                    G[i] = g[s, 0] * b[col + i] + g[s, 1] * b[col + n + i]
                    G[i] += g[s, 2] * b[col + 2 * n + i]
            # elastic field and tau = r f - E - G
            for i in range(n):
                h = q[s, i]
                if ekind == ELASTIC_LIGAMENT:
                    # e1 cos(beta) + P, e2 beta, e3 4 k R^2, e4 the increment that is
                    # this coordinate (its cosine and sine are the features'), or -1
                    ki = int(e4[i])
                    if ki >= 0:  # cos, sin(beta + h) by angle addition
                        cb, sb = cos_beta[i], sin_beta[i]
                        cbh = cb * ci[ki] - sb * si[ki]
                        sbh = sb * ci[ki] + cb * si[ki]
                    else:
                        bh = h + e2[i]
                        cbh, sbh = math.cos(bh), math.sin(bh)
                    E[i] = (e1[i] - cbh) * sbh * math.tanh(h * ks) * e3[i]
                elif ekind == ELASTIC_LINEAR:  # e1 k, e2 q0
                    E[i] = e1[i] * (h - e2[i])
                elif ekind == ELASTIC_GIVEN:
                    E[i] = E_in[s, i]
                out_tau[s, i] = r[i] * f[s] - E[i] - G[i]
            # joint limits
            ok = True
            for jj in range(nj):
                ang = 0.0
                for i in range(n):
                    ang += q[s, i] * St[i, jj]
                ang += c0[jj]
                if not (ang >= lo[jj] and ang <= hi[jj]):
                    ok = False
            # condition number and triangular substitution
            cond = _condition(A, n, upper, a9, t9, i9)
            bad = False
            if upper:
                for i in range(n - 1, -1, -1):
                    acc = 0.0
                    for j in range(i + 1, n):
                        acc += A[i, j] * x[j]
                    x[i] = (out_tau[s, i] - acc) / A[i, i]
            else:
                for i in range(n):
                    acc = 0.0
                    for j in range(i):
                        acc += A[i, j] * x[j]
                    x[i] = (out_tau[s, i] - acc) / A[i, i]
            for i in range(n):
                if A[i, i] == 0 or not math.isfinite(x[i]):
                    bad = True
            finite = True
            flags = 0
            for k in range(m):
                out_raw[s, k] = x[k]
                fk = _nonneg(x[k])
                out_forces[s, k] = fk
                if not math.isfinite(fk):
                    finite = False
                out_clipped[s, k] = x[k] < -clip_tol
            for i in range(n):
                acc = 0.0
                for k in range(m):
                    acc += A[i, k] * out_forces[s, k]
                out_resid[s, i] = acc - out_tau[s, i]
            if store_A:
                for i in range(n):
                    for k in range(m):
                        out_A[s, i, k] = A[i, k]
            out_cond[s] = cond
            ill = cond > max_cond
            if ill:
                flags |= 1
            if not ok:
                flags |= 2
            if not ill and ok and finite:
                flags |= 4
            if bad:
                flags |= 8
            out_flags[s] = flags
