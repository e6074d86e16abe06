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

The stage-2 minimiser is unique, so both paths agree to round-off even where stage 1
has many solutions (tests: ``tests/test_relaxed_kernel.py``). Imported on the first
compiled solve; with numba missing the module is not used (the estimators run the
reference solver, see :mod:`handmodel.estimation.relaxed_fast`).

Level codes: 0 none, 1 ``fixed``, 2 ``friction``, 3 ``located``, 4 ``free``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}
_EPS = 2.220446049250313e-16
#: Ridge of the reference's second stage (:data:`handmodel.estimation.relaxed._RIDGE`).
_SQRT_RIDGE = 1e-5
#: Status codes of a sample.
OK, NOT_CONVERGED = 0, 1
#: Most generators of one phalanx, penalty rows of one phalanx.
_GEN, _ROWS = 4, 3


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


@nb.njit(**_JIT)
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
def _nnls(A, m, n, b, x, maxiter, ws):
    """Lawson-Hanson NNLS of ``A[:m, :n] x = b[:m]``, ``x[:n] >= 0``; ``False`` if it
    does not converge within ``maxiter`` inner iterations."""
    passive, w, s, cols, Q, R, v, resid = ws
    norm1 = 0.0
    for j in range(n):
        cs = 0.0
        for t in range(m):
            cs += abs(A[t, j])
        norm1 = max(norm1, cs)
    tol = 10.0 * _EPS * norm1 * max(m, n)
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


# ---------------------------------------------------------------------- one model
@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def _lexicographic(A, n, p, tau, R, r, c1, c, sc):
    """:func:`handmodel.estimation.relaxed.lexicographic_nnls` given stage 1's ``c1``;
    writes ``c``; returns a status (:data:`OK`, :data:`NOT_CONVERGED`)."""
    (basis, v, Z, RZ, M, E, Qe, Te, Ti, Gz, qf, h, w, ws, El, el, u, keep) = sc
    for j in range(p):
        c[j] = c1[j]
    anyr = False
    for i in range(r):
        for j in range(p):
            if R[i, j] != 0.0:
                anyr = True
    if not anyr:
        return OK
    # null space of A: complete the row space's basis with the unit vectors
    rank = _rank_rows(A, n, p, 1e-12, basis, v)
    d = p - rank
    if d == 0:
        return OK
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
        return OK  # cannot happen in exact arithmetic; keep stage 1 as the reference does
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
            return OK  # singular: keep stage 1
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
        return OK  # infeasible in floating point: stage 1 stands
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
        return OK
    for t in range(p):
        if c[t] < 0.0:
            c[t] = 0.0
    return OK


@nb.njit(**_JIT)
def _fit(Na, Nb, T, Fx, s, tau, codes, anchor, mu, full_rank, limit, out_w, out_r, sc):
    """:func:`handmodel.estimation.relaxed.fit_model` for model ``codes`` at sample ``s``:
    writes the (m, 3) wrench and (n,) residual; returns ``(status, penalty, norm)``.
    ``limit < 0``: no limit."""
    A, W, R, c1, c, rs = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5]
    ws = sc[6]
    lex = sc[7]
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
    if not _nnls(A, n, p, tau, c1, 50 * max(p, 1), ws):
        return NOT_CONVERGED, 0.0, 0.0
    nrm1 = 0.0
    for i in range(n):
        t = -tau[i]
        for j in range(p):
            t += A[i, j] * c1[j]
        nrm1 += t * t
    nrm1 = math.sqrt(nrm1)
    penalty = 0.0
    if limit >= 0.0 and nrm1 > limit:
        for j in range(p):
            c[j] = c1[j]
        penalty = np.inf
    else:
        if _lexicographic(A, n, p, tau, R, r, c1, c, lex) != OK:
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
            rs[i] = acc
            penalty += acc * acc
    return OK, penalty, math.sqrt(nrm)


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
        np.zeros(r),  # R c
        ws,
        lex,
    )


# ---------------------------------------------------------------------- batches
@nb.njit(**_JIT)
def select_sample(
    Na,
    Nb,
    T,
    Fx,
    s,
    tau,
    models,
    starts,
    top,
    anchor,
    mu,
    full_rank,
    limit,
    wrench,
    residual,
    sc,
    tw,
    tr,
):
    """:func:`handmodel.estimation.located._select` at sample ``s``: writes the chosen
    model's wrench and residual; returns ``(status, model index)``."""
    n = tau.shape[0]
    # the most relaxed model contains every other: its stage-1 residual decides first
    st, pen, nrm = _fit(Na, Nb, T, Fx, s, tau, models[top], anchor, mu, full_rank, 0.0, tw, tr, sc)
    if st != OK:
        return st, top
    if nrm > limit:
        st, pen, nrm = _fit(
            Na,
            Nb,
            T,
            Fx,
            s,
            tau,
            models[top],
            anchor,
            mu,
            full_rank,
            -1.0,
            wrench,
            residual,
            sc,
        )
        return st, top
    m = models.shape[1]
    for g in range(starts.shape[0] - 1):
        best, best_pen, best_nrm = -1, np.inf, np.inf
        for k in range(starts[g], starts[g + 1]):
            st, pen, nrm = _fit(
                Na, Nb, T, Fx, s, tau, models[k], anchor, mu, full_rank, limit, tw, tr, sc
            )
            if st != OK:
                return st, k
            if nrm <= limit and (pen < best_pen or (pen == best_pen and nrm < best_nrm)):
                best, best_pen, best_nrm = k, pen, nrm
                for j in range(m):
                    for a in range(3):
                        wrench[j, a] = tw[j, a]
                for i in range(n):
                    residual[i] = tr[i]
        if best >= 0:
            return OK, best
    st, pen, nrm = _fit(
        Na, Nb, T, Fx, s, tau, models[top], anchor, mu, full_rank, -1.0, wrench, residual, sc
    )
    return st, top


@nb.njit(**_JIT)
def _run(
    Na,
    Nb,
    T,
    Fx,
    tau,
    models,
    starts,
    top,
    anchor,
    mu,
    full_rank,
    limits,
    start,
    stop,
    wrench,
    residual,
    chosen,
    status,
):
    """Samples ``start:stop``: one model (``starts`` empty: ``models[top]`` fitted
    without limit, ``friction_cone``) or the selection of ``located``."""
    n, m = tau.shape[1], models.shape[1]
    sc = scratch(n, m)
    tw = np.zeros((m, 3))
    tr = np.zeros(n)
    for s in range(start, stop):
        if starts.shape[0] == 0:
            st, _, _ = _fit(
                Na,
                Nb,
                T,
                Fx,
                s,
                tau[s],
                models[top],
                anchor,
                mu,
                full_rank,
                -1.0,
                wrench[s],
                residual[s],
                sc,
            )
            k = top
        else:
            st, k = select_sample(
                Na,
                Nb,
                T,
                Fx,
                s,
                tau[s],
                models,
                starts,
                top,
                anchor,
                mu,
                full_rank,
                limits[s],
                wrench[s],
                residual[s],
                sc,
                tw,
                tr,
            )
        status[s] = st
        chosen[s] = k


#: Samples per parallel block.
BLOCK = 64


@nb.njit(**{**_JIT, "parallel": True})
def run_parallel(
    Na,
    Nb,
    T,
    Fx,
    tau,
    models,
    starts,
    top,
    anchor,
    mu,
    full_rank,
    limits,
    wrench,
    residual,
    chosen,
    status,
):
    """:func:`_run` over every sample, blocks of :data:`BLOCK` on numba's threads."""
    N = tau.shape[0]
    blocks = (N + BLOCK - 1) // BLOCK
    for b in nb.prange(blocks):
        _run(
            Na,
            Nb,
            T,
            Fx,
            tau,
            models,
            starts,
            top,
            anchor,
            mu,
            full_rank,
            limits,
            b * BLOCK,
            min(N, (b + 1) * BLOCK),
            wrench,
            residual,
            chosen,
            status,
        )


@nb.njit(**_JIT)
def run_serial(
    Na,
    Nb,
    T,
    Fx,
    tau,
    models,
    starts,
    top,
    anchor,
    mu,
    full_rank,
    limits,
    wrench,
    residual,
    chosen,
    status,
):
    """:func:`_run` over every sample on the calling thread (one sample: a stream)."""
    _run(
        Na,
        Nb,
        T,
        Fx,
        tau,
        models,
        starts,
        top,
        anchor,
        mu,
        full_rank,
        limits,
        0,
        tau.shape[0],
        wrench,
        residual,
        chosen,
        status,
    )


@nb.njit(**_JIT)
def _surface_maps(o, N_a, N_b, T):
    """Fill one sample's (1, n, m) columns from the feature products ``o``
    (:class:`handmodel.estimation._relaxed_columns.PlanarColumns` layout)."""
    n, m = N_a.shape[1], N_a.shape[2]
    nm = n * m
    for i in range(n):
        for k in range(m):
            j = i * m + k
            N_a[0, i, k] = o[j] * o[2 * nm + j] + o[nm + j] * o[3 * nm + j]
            s = 4 * nm
            N_b[0, i, k] = o[s + j] * o[s + 2 * nm + j] + o[s + nm + j] * o[s + 3 * nm + j]
            s = 8 * nm
            T[0, i, k] = o[s + j] * o[s + 2 * nm + j] + o[s + nm + j] * o[s + 3 * nm + j]


@nb.njit(**_JIT)
def stream_step(
    o,
    Na,
    Nb,
    T,
    Fx,
    tau,
    models,
    starts,
    top,
    anchor,
    mu,
    full_rank,
    limits,
    wrench,
    residual,
    chosen,
    status,
    forces,
    tangential,
    location,
):
    """One streamed sample: its columns from ``o``, the solve, and the per-phalanx
    results as :func:`handmodel.estimation.relaxed.assemble` gives them."""
    _surface_maps(o, Na, Nb, T)
    _run(
        Na,
        Nb,
        T,
        Fx,
        tau,
        models,
        starts,
        top,
        anchor,
        mu,
        full_rank,
        limits,
        0,
        1,
        wrench,
        residual,
        chosen,
        status,
    )
    m = models.shape[1]
    big = 0.0
    for k in range(m):
        big = max(big, abs(wrench[0, k, 0]))
    tiny = 1e-12 * max(big, 1e-300)
    for k in range(m):
        lam = wrench[0, k, 0]
        if lam > tiny:
            forces[k] = lam
            tangential[k] = wrench[0, k, 1]
            location[k] = min(max(wrench[0, k, 2] / lam, 0.0), 1.0)
        else:
            forces[k] = 0.0
            tangential[k] = 0.0
            location[k] = np.nan
    return status[0]
