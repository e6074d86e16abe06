"""Private: the compiled solver of the relaxed estimators (``friction_cone``, ``located``).

The same algorithm as the reference path of :mod:`handmodel.estimation.relaxed`
(:func:`~handmodel.estimation.relaxed.fit_model`,
:func:`~handmodel.estimation.relaxed.lexicographic_nnls` and the model selection of
:mod:`handmodel.estimation.located`), step for step, written for the problems these
estimators solve: ``n`` torques (a finger's coordinates), at most four generators per
phalanx. Every linear-algebra step is a small loop on preallocated scratch arrays
instead of a LAPACK call:

* stage 1, ``min ||A c - tau||`` over ``c >= 0``: Lawson and Hanson's active-set NNLS,
  its least squares on the passive set by modified Gram-Schmidt applied twice;
* the null space ``Z`` of ``A`` and the rank tests: Gram-Schmidt with the reference's
  relative tolerance (``1e-12`` of the largest row, like the singular values);
* stage 2, ``min ||M c||`` over the stage-1 minimisers: the same least-distance
  program (Lawson and Hanson, ch. 23) solved through the NNLS of its dual, with the
  reference's fallbacks (stage-1 solution kept when the dual loses accuracy).

Two exact shortcuts the reference does not take: stage 2 runs on the face of the cone
that holds stage 1's fit only (:func:`_second_stage`), and stage 1 can start from the
previous sample's passive set, kept only where its KKT conditions hold (:func:`_fit`).

The stage-2 minimiser is unique, so both paths agree to round-off even where stage 1
has many solutions (tests: ``tests/test_relaxed_kernel.py``,
``tests/test_relaxed_warm.py``). Imported on the first
compiled solve; with numba missing the module is not used (the estimators run the
reference solver, see :mod:`handmodel.estimation.relaxed_fast`).

This module fits one contact model at one sample (:func:`_fit`); the algebra is in
:mod:`handmodel.estimation._relaxed_algebra`, the loops over samples in
:mod:`handmodel.estimation._relaxed_batch`. Level codes: 0 none, 1 ``fixed``,
2 ``friction``, 3 ``located``, 4 ``free``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._relaxed_algebra import _INLINE, _JIT, _ldp, _nnls, _nnls_warm, _orthonormalise, _rank_rows

#: Ridge of the reference's second stage (:data:`handmodel.estimation.relaxed._RIDGE`).
_SQRT_RIDGE = 1e-5
#: Status codes of a sample.
OK, NOT_CONVERGED = 0, 1
#: Second stage only: it kept the stage-1 solution (a fallback, or no penalty) where
#: stage 1 has many solutions, so the result depends on which one stage 1 returned.
KEPT = 2
#: ``limit`` of :func:`_fit` that asks for stage 1 only.
STAGE1 = -2.0
#: Columns whose stage-1 dual is below ``-_FACE`` x column norm x ``|tau|`` lie off the
#: face of the cone that holds the fit: every stage-1 minimiser leaves them at zero.
_FACE = 1e-9
#: Most generators of one phalanx, penalty rows of one phalanx.
_GEN, _ROWS = 4, 3


# ---------------------------------------------------------------------- one model
@nb.njit(**_INLINE)
def _generators(Na, Nb, T, Fx, s, code, k, us, mu, A, col, W, R, row, full_rank):
    """Write phalanx ``k``'s generator columns into ``A`` from column ``col``, their
    wrench map into ``W[:, col:]`` and their penalty and wrench-null rows into ``R``
    from row ``row``; return ``(columns, rows)`` written."""
    n = A.shape[0]
    if code == 1:
        for i in range(n):
            A[i, col] = Fx[s, i, k]
        W[0, col], W[1, col], W[2, col] = 1.0, 0.0, us
        return 1, 0
    if code == 2:
        for i in range(n):
            ns = (1.0 - us) * Na[s, i, k] + us * Nb[s, i, k]
            A[i, col] = ns + mu * T[s, i, k]
            A[i, col + 1] = ns - mu * T[s, i, k]
        W[0, col], W[1, col], W[2, col] = 1.0, mu, us
        W[0, col + 1], W[1, col + 1], W[2, col + 1] = 1.0, -mu, us
        R[row, col], R[row, col + 1] = mu, -mu
        if full_rank:
            return 2, 1
        R[row + 1, col], R[row + 1, col + 1] = math.sqrt(0.5), -math.sqrt(0.5)
        return 2, 2
    if code == 3:
        for i in range(n):
            A[i, col] = Na[s, i, k]
            A[i, col + 1] = Nb[s, i, k]
        W[0, col], W[1, col], W[2, col] = 1.0, 0.0, 0.0
        W[0, col + 1], W[1, col + 1], W[2, col + 1] = 1.0, 0.0, 1.0
        R[row, col], R[row, col + 1] = -us, 1.0 - us
        return 2, 1
    for i in range(n):
        t = mu * T[s, i, k]
        A[i, col] = Na[s, i, k] + t
        A[i, col + 1] = Na[s, i, k] - t
        A[i, col + 2] = Nb[s, i, k] + t
        A[i, col + 3] = Nb[s, i, k] - t
    for j in range(4):
        tan = mu if j % 2 == 0 else -mu
        at = 0.0 if j < 2 else 1.0
        W[0, col + j], W[1, col + j], W[2, col + j] = 1.0, tan, at
        R[row, col + j] = tan
        R[row + 1, col + j] = at - us
    if full_rank:
        for j in range(4):
            R[row + 2, col + j] = 0.5 if j == 0 or j == 3 else -0.5
        return 4, 3
    h = math.sqrt(0.5)
    for j in range(4):
        R[row + 2, col + j] = (h if j == 0 else -h) if j < 2 else 0.0
        R[row + 3, col + j] = (h if j == 2 else -h) if j >= 2 else 0.0
    return 4, 4


@nb.njit(**_JIT)
def _lexicographic(A, n, p, tau, R, r, c1, c, sc):
    """:func:`handmodel.estimation.relaxed.lexicographic_nnls` given stage 1's ``c1``;
    writes ``c``; returns a status (:data:`OK`, :data:`KEPT`, :data:`NOT_CONVERGED`)."""
    (basis, v, Z, RZ, M, E, Qe, Te, Ti, Gz, qf, h, w, ws, El, el, u, keep) = sc
    for j in range(p):
        c[j] = c1[j]
    # null space of A: complete the row space's basis with the unit vectors
    rank = _rank_rows(A, n, p, 1e-12, basis, v)
    d = p - rank
    if d == 0:
        return OK  # stage 1's minimiser is unique
    anyr = False
    for i in range(r):
        for j in range(p):
            if R[i, j] != 0.0:
                anyr = True
    if not anyr:
        return KEPT
    k = rank
    for e in range(p):
        if k == p:
            break
        for t in range(p):
            v[t] = 0.0
        v[e] = 1.0
        nrm = _orthonormalise(v, basis, k, p)
        if nrm > 0.1:  # some unit vector keeps >= 1/sqrt(p) outside a k < p span
            for t in range(p):
                basis[k, t] = v[t] / nrm
            k += 1
    if k < p:
        return KEPT  # cannot happen in exact arithmetic; keep stage 1 as the reference does
    for a in range(d):
        for t in range(p):
            Z[t, a] = basis[rank + a, t]
    # does the penalty fix every null direction? else a tiny ridge breaks the tie
    for i in range(r):
        for a in range(d):
            s = 0.0
            for t in range(p):
                s += R[i, t] * Z[t, a]
            RZ[a, i] = s  # transposed: rank of the columns of R Z
    rz_rank = _rank_rows(RZ, d, r, 1e-9, basis, v)
    rows = r
    for i in range(r):
        for t in range(p):
            M[i, t] = R[i, t]
    if rz_rank < d:
        for i in range(p):
            for t in range(p):
                M[r + i, t] = _SQRT_RIDGE if i == t else 0.0
        rows = r + p
    # E = M Z, f = -M c1 (stored in qf's role below)
    for i in range(rows):
        for a in range(d):
            s = 0.0
            for t in range(p):
                s += M[i, t] * Z[t, a]
            E[i, a] = s
    # QR of E by columns (Gram-Schmidt twice): Qe (d, rows), Te upper (d, d)
    for a in range(d):
        for i in range(rows):
            v[i] = E[i, a]
        for b in range(a):
            Te[b, a] = 0.0
        for _ in range(2):
            for b in range(a):
                dd = 0.0
                for i in range(rows):
                    dd += Qe[b, i] * v[i]
                Te[b, a] += dd
                for i in range(rows):
                    v[i] -= dd * Qe[b, i]
        nrm = 0.0
        for i in range(rows):
            nrm += v[i] * v[i]
        nrm = math.sqrt(nrm)
        if nrm == 0.0:
            return KEPT  # singular: keep stage 1
        Te[a, a] = nrm
        for i in range(rows):
            Qe[a, i] = v[i] / nrm
    # Ti = Te^-1 (upper triangular)
    for a in range(d):
        for b in range(d):
            Ti[a, b] = 0.0
    for b in range(d):
        Ti[b, b] = 1.0 / Te[b, b]
        for a in range(b - 1, -1, -1):
            s = 0.0
            for t in range(a + 1, b + 1):
                s += Te[a, t] * Ti[t, b]
            Ti[a, b] = -s / Te[a, a]
    # Gz = Z Ti, qf = Q^T f with f = -M c1
    for t in range(p):
        for b in range(d):
            s = 0.0
            for a in range(b + 1):
                s += Z[t, a] * Ti[a, b]
            Gz[t, b] = s
    for a in range(d):
        s = 0.0
        for i in range(rows):
            fi = 0.0
            for t in range(p):
                fi -= M[i, t] * c1[t]
            s += Qe[a, i] * fi
        qf[a] = s
    size = 1e-300
    for t in range(p):
        size = max(size, abs(c1[t]))
    for t in range(p):
        s = -c1[t]
        for a in range(d):
            s -= Gz[t, a] * qf[a]
        h[t] = s
    # keep an unnormalised copy of Gz: _ldp normalises its argument in place
    for t in range(p):
        for a in range(d):
            E[t, a] = Gz[t, a]
    status = _ldp(E, p, d, h, 1e-12 * size, w, ws, El, el, u, keep)
    if status == 2:
        return NOT_CONVERGED
    if status == 1:
        return KEPT  # infeasible in floating point: stage 1 stands
    lo = 0.0
    for t in range(p):
        s = c1[t]
        for a in range(d):
            s += Gz[t, a] * (w[a] + qf[a])
        c[t] = s
        lo = min(lo, s)
    if lo < -1e-9 * size:
        for t in range(p):
            c[t] = c1[t]
        return KEPT
    for t in range(p):
        if c[t] < 0.0:
            c[t] = 0.0
    return OK


@nb.njit(**_INLINE)
def _second_stage(A, n, p, tau, R, r, c1, c, sc):
    """:func:`_lexicographic` on the face of the cone that holds stage 1's fit.

    With ``y = A c1`` and the dual ``w = A^T (tau - y) <= 0``, every stage-1 minimiser
    ``c`` has ``c^T w = y^T (tau - y) = 0``, so ``c_j = 0`` wherever ``w_j < 0``: those
    columns leave the second stage without changing its solution. Where the face's
    columns are independent (a fit outside the cone, in general) the minimiser is
    ``c1`` itself and no second stage runs. Writes ``c``; returns a status."""
    AF, RF, c1F, cF, face, rb, rv = sc[8], sc[9], sc[10], sc[11], sc[12], sc[13], sc[14]
    tn = 0.0
    for i in range(n):
        t = -tau[i]
        for j in range(p):
            t += A[i, j] * c1[j]
        rv[i] = t
        tn += tau[i] * tau[i]
    tn = math.sqrt(tn)
    pf = 0
    for j in range(p):
        d, an = 0.0, 0.0
        for i in range(n):
            d -= A[i, j] * rv[i]
            an += A[i, j] * A[i, j]
        if d >= -_FACE * math.sqrt(an) * tn or c1[j] != 0.0:
            face[pf] = j
            pf += 1
    for j in range(pf):
        for i in range(n):
            AF[i, j] = A[i, face[j]]
        for i in range(r):
            RF[i, j] = R[i, face[j]]
        c1F[j] = c1[face[j]]
    for j in range(p):
        c[j] = c1[j]
    if _rank_rows(AF, n, pf, 1e-12, rb, rv) == pf:
        return OK  # the minimiser is unique: c1
    if pf == p:
        return _lexicographic(A, n, p, tau, R, r, c1, c, sc[7])
    st = _lexicographic(AF, n, pf, tau, RF, r, c1F, cF, sc[7])
    for j in range(pf):
        c[face[j]] = cF[j]
    return st


@nb.njit(**_INLINE)
def _fit(
    Na,
    Nb,
    T,
    Fx,
    s,
    tau,
    codes,
    anchor,
    mu,
    full_rank,
    limit,
    out_w,
    out_r,
    sc,
    warm,
    start,
    reuse,
):
    """:func:`handmodel.estimation.relaxed.fit_model` for model ``codes`` at sample ``s``:
    writes the (m, 3) wrench and (n,) residual; returns ``(status, penalty, norm)``.
    ``limit < 0``: no limit; :data:`STAGE1`: stage 1 only (infinite penalty).

    Stage 1 starts from the passive set ``start[:p]`` (this model's at the previous
    sample) when ``warm``, kept only if it passes the KKT test of
    :func:`handmodel.estimation._relaxed_algebra._nnls_warm`; ``start[:p]`` is set to
    the passive set found and ``start[-1]`` to whether the warm start held. Where
    stage 1 has many solutions and the second stage keeps the warm one
    (:data:`KEPT`), stage 1 is solved again cold, so a warm start never changes the
    result. ``reuse``: stage 1 of this model at this sample is already in
    ``sc`` (the previous call, with a limit it exceeded)."""
    A, W, R, c1, c = sc[0], sc[1], sc[2], sc[3], sc[4]
    info = sc[15]
    n = A.shape[0]
    m = codes.shape[0]
    col, row = 0, 0
    for k in range(m):
        if codes[k] != 0:
            dc, dr = _generators(
                Na,
                Nb,
                T,
                Fx,
                s,
                codes[k],
                k,
                anchor[k],
                mu,
                A,
                col,
                W,
                R,
                row,
                full_rank[k, codes[k]],
            )
            for i in range(row, row + dr):
                for j in range(col):
                    R[i, j] = 0.0
            for i in range(row):
                for j in range(col, col + dc):
                    R[i, j] = 0.0
            col += dc
            row += dr
    p, r = col, row
    for k in range(m):
        out_w[k, 0] = 0.0
        out_w[k, 1] = 0.0
        out_w[k, 2] = 0.0
    if p == 0:
        nrm = 0.0
        for i in range(n):
            out_r[i] = -tau[i]
            nrm += tau[i] * tau[i]
        return OK, 0.0, math.sqrt(nrm)
    if not reuse:
        info[0] = 0
        if warm and _nnls_warm(A, n, p, tau, c1, sc[6], start):
            info[0] = 1
        elif not _stage1(A, n, p, tau, c1, sc[6], start):
            return NOT_CONVERGED, 0.0, 0.0
        start[start.shape[0] - 1] = info[0] == 1
    nrm1 = 0.0
    for i in range(n):
        t = -tau[i]
        for j in range(p):
            t += A[i, j] * c1[j]
        nrm1 += t * t
    nrm1 = math.sqrt(nrm1)
    penalty = 0.0
    if limit == STAGE1 or (limit >= 0.0 and nrm1 > limit):
        for j in range(p):
            c[j] = c1[j]
        penalty = np.inf
    else:
        for _ in range(2):
            st = _second_stage(A, n, p, tau, R, r, c1, c, sc)
            if st != KEPT or info[0] == 0:
                break
            info[0] = 0  # the result depends on the warm start: solve stage 1 cold
            start[start.shape[0] - 1] = False
            if not _stage1(A, n, p, tau, c1, sc[6], start):
                return NOT_CONVERGED, 0.0, 0.0
        if st == NOT_CONVERGED:
            return NOT_CONVERGED, 0.0, 0.0
    col = 0
    for k in range(m):
        if codes[k] != 0:
            dc = 1 if codes[k] == 1 else (4 if codes[k] == 4 else 2)
            for a in range(3):
                acc = 0.0
                for j in range(col, col + dc):
                    acc += W[a, j] * c[j]
                out_w[k, a] = acc
            col += dc
    nrm = 0.0
    for i in range(n):
        t = -tau[i]
        for j in range(p):
            t += A[i, j] * c[j]
        out_r[i] = t
        nrm += t * t
    if penalty == 0.0:
        for i in range(r):
            acc = 0.0
            for j in range(p):
                acc += R[i, j] * c[j]
            penalty += acc * acc
    return OK, penalty, math.sqrt(nrm)


@nb.njit(**_JIT)
def _stage1(A, n, p, tau, c1, ws, start):
    """Cold stage 1 into ``c1``, its passive set into ``start``; ``False``: no
    convergence."""
    if not _nnls(A, n, p, tau, c1, 50 * max(p, 1), ws):
        return False
    passive = ws[0]
    for j in range(p):
        start[j] = passive[j]
    return True


@nb.njit(**_JIT)
def scratch(n, m):
    """Scratch arrays of one thread for fingers of ``n`` coordinates and ``m`` phalanges."""
    p = _GEN * m
    r = (_ROWS + 1) * m
    big = max(p, n, r) + p + 2
    ws = (
        np.zeros(big, np.bool_),
        np.zeros(big),
        np.zeros(big),
        np.zeros(big, np.int64),
        np.zeros((big, big)),
        np.zeros((big, big)),
        np.zeros(big),
        np.zeros(big),
    )
    lex = (
        np.zeros((big, big)),  # basis
        np.zeros(big + p),  # v
        np.zeros((p, p)),  # Z
        np.zeros((big, big)),  # RZ
        np.zeros((r + p, p)),  # M
        np.zeros((big + p, big)),  # E (also the LDP's G)
        np.zeros((big, r + p)),  # Qe
        np.zeros((p, p)),  # Te
        np.zeros((p, p)),  # Ti
        np.zeros((p, p)),  # Gz
        np.zeros(p),  # qf
        np.zeros(p),  # h
        np.zeros(p),  # w
        ws,
        np.zeros((p + 1, p)),  # El: the dual's matrix
        np.zeros(p + 1),  # el
        np.zeros(p),  # u
        np.zeros(p, np.int64),  # keep
    )
    return (
        np.zeros((n, p)),  # A
        np.zeros((3, p)),  # W
        np.zeros((r, p)),  # R
        np.zeros(p),  # c1
        np.zeros(p),  # c
        np.zeros(r),  # R c (unused)
        ws,
        lex,
        np.zeros((n, p)),  # AF: the face's columns
        np.zeros((r, p)),  # RF
        np.zeros(p),  # c1F
        np.zeros(p),  # cF
        np.zeros(p, np.int64),  # face
        np.zeros((big, big)),  # rank basis
        np.zeros(big),  # v
        np.zeros(2, np.int64),  # info: [stage 1 from the warm start]
    )
