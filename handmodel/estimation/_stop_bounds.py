"""Private: the least and greatest force of each phalanx at a joint stop (numba).

The solutions that fit the augmented balance of :mod:`._stop_kernel` as well as its
least-squares solution form the polytope ``P = {x >= 0 : M x = b}`` (``M = [A, C]``
(n, nv), ``b`` the fitted torques scaled to order 1). The least and greatest force
``x_j`` (j < n) over ``P`` are two linear programmes per phalanx, solved exactly here:

* :func:`bounds_all` enumerates the basic solutions (every set of ``n`` independent
  columns, at most 20) and the extreme rays of the recession cone (a basis and one more
  column): the optimum of a bounded linear programme is at a vertex, and it is unbounded
  exactly when a ray raises the force. Every decision (the independence of a basis, the
  feasibility of its vertex, a ray's sign) is taken only with a margin; closer calls
  return :data:`FALLBACK` (the caller hands the sample to the NumPy path). It also
  records in ``rec`` (a warm-start row, :data:`WARM_W` integers) a basis that proves
  each bound, as below.
* :func:`bounds_warm` solves only the bases recorded for the previous sample (one
  elimination each, typically one basis for every bound) and accepts a bound only with
  its proof: a feasible basis whose reduced costs have the sign of optimality (moving
  any column off the basis into the solution does not lower, for the least force, or
  raise, for the greatest, ``x_j``: the KKT conditions of the linear programme, which
  is convex, so the vertex is a global optimum), or a ray ``d >= 0``, ``M d = 0`` with
  ``d_j > 0`` (the greatest force unbounded, ``P`` being non-empty). It returns
  :data:`FALLBACK` when a bound lacks its proof (the posture moved, the stops changed,
  a close call), and the caller runs :func:`bounds_all`.

At a basis ``B`` (columns ``cols``) the vertex is ``x_B = B^-1 b`` and moving column
``e`` into the solution at rate ``t`` changes it by ``t Y_e``, ``B Y_e = -M_e``: the
reduced cost of ``x_j`` (``j`` the ``p``-th basic column) along ``e`` is ``Y_e[p]``.
Reduced costs within :data:`TIE` of zero (an edge along which the force stays put, as
the triangular maps give structurally) count as optimal either way: the value moves by
round-off along them. Both functions agree to round-off wherever both solve
(``tests/test_compiled_stops.py``, ``tests/test_stop_warm.py``). Units: torques [N m],
forces [N].

numba's disk cache of :mod:`._paper_kernel` holds these functions compiled into its
own and is keyed by that file alone: after editing this one, delete the ``*.nbi`` and
``*.nbc`` files of ``_paper_kernel`` in ``__pycache__``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._jit import JIT as _JIT

#: Relative margin of every decision of the stop solver (round-off is about 1e-16 of
#: its scale).
AMB = 1e-11
#: Returned by the stop solver: solved; left to the NumPy path (or, from
#: :func:`bounds_warm`, to :func:`bounds_all`).
SOLVED, FALLBACK = 0, 1
#: Feasibility of a basic solution: accepted above ``-FEAS``, ambiguous down to ``-FEAS_AMB``
#: (relative to its largest entry; HiGHS accepts a violation of 1e-7).
FEAS, FEAS_AMB = 1e-12, 1e-6
#: Reduced costs within ``TIE`` of zero (relative to their column's scale) are ties.
TIE = 1e-12
#: Scratch lengths (floats, integers) of :func:`bounds_all` and :func:`bounds_warm`.
BOUNDS_F, BOUNDS_I = 51, 12
#: Length of a warm-start row: ``[0]`` 1 when the records are complete (0: none, -1:
#: warm starts off), ``[1:4]`` the stop codes they were made for, then per phalanx ``j``
#: from ``4 + 9 j``: the bases (three columns, ``-1``: none) proving its least force,
#: its greatest force, and its greatest force unbounded (a ray from that basis).
WARM_W = 31
_LO, _HI, _RAY = 0, 3, 6


@nb.njit(**_JIT)
def _solve_basis(M, n, cols, K, B, Y):
    """``Y[:, :K]`` solving ``M[:, cols] Y = B[:, n : n + K]`` (the right-hand sides
    placed there by the caller) by Gaussian elimination with partial pivoting on ``B``
    (3, 3 + K); returns ``|det|`` over the product of the column norms (0: singular)."""
    vol = 1.0
    for c in range(n):
        nrm = 0.0
        for i in range(n):
            B[i, c] = M[i, cols[c]]
            nrm += B[i, c] * B[i, c]
        if not nrm > 0:
            return 0.0
        vol /= math.sqrt(nrm)
    W = n + K
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(B[i, c]) > abs(B[p, c]):
                p = i
        if p != c:
            for t in range(W):
                B[c, t], B[p, t] = B[p, t], B[c, t]
        piv = B[c, c]
        vol *= abs(piv)
        if piv == 0.0:
            return 0.0
        for i in range(c + 1, n):
            fct = B[i, c] / piv
            for t in range(c, W):
                B[i, t] -= fct * B[c, t]
    for r in range(K):
        for c in range(n - 1, -1, -1):
            acc = B[c, n + r]
            for t in range(c + 1, n):
                acc -= B[c, t] * Y[t, r]
            Y[c, r] = acc / B[c, c]
    return vol


@nb.njit(**_JIT)
def _basis(M, n, nv, b, cols, ents, B, Y):
    """The vertex of basis ``cols[:n]`` (``Y[:, 0]``) and its edges ``Y[:, r]``, ``B Y_r =
    -M_e`` for each column ``e = ents[r]`` off it (``r >= 1``); returns ``(K, vol)``:
    the number of right-hand sides and :func:`_solve_basis`'s volume."""
    K = 1
    for i in range(n):
        B[i, n] = b[i]
    for e in range(nv):
        inb = False
        for c in range(n):
            if cols[c] == e:
                inb = True
        if not inb:
            ents[K] = e
            for i in range(n):
                B[i, n + K] = -M[i, e]
            K += 1
    return K, _solve_basis(M, n, cols, K, B, Y)


@nb.njit(**_JIT)
def _feasible(Y, n):
    """1: the vertex ``Y[:, 0]`` is feasible, 0: not, -1: too close to call."""
    ys = 0.0
    ymin = np.inf
    for c in range(n):
        ys = max(ys, abs(Y[c, 0]))
        ymin = min(ymin, Y[c, 0])
    if ymin >= -FEAS * ys:
        return 1
    if ymin >= -FEAS_AMB * ys:
        return -1
    return 0


@nb.njit(**_JIT)
def _ray(Y, n, r):
    """Edge ``r`` as a ray of the recession cone: 1 (``Y[:, r] >= 0``), 0 (not), -1 (too
    close to call); and its scale ``max(1, |Y[:, r]|)``."""
    ds = 1.0
    dmin = np.inf
    for c in range(n):
        ds = max(ds, abs(Y[c, r]))
        dmin = min(dmin, Y[c, r])
    if dmin < -FEAS_AMB * ds:
        return 0, ds
    if dmin < -FEAS * ds:
        return -1, ds
    return 1, ds


@nb.njit(**_JIT)
def _position(cols, n, j):
    """Position of column ``j`` in the basis, -1 if it is off it."""
    for c in range(n):
        if cols[c] == j:
            return c
    return -1


@nb.njit(**_JIT)
def _optimal(Y, n, K, p, sense):
    """Whether the feasible vertex minimises (``sense = 1``) or maximises (``-1``) its
    ``p``-th basic variable: every reduced cost ``sense Y[p, r] >= -TIE`` of its scale."""
    for r in range(1, K):
        ds = 1.0
        for c in range(n):
            ds = max(ds, abs(Y[c, r]))
        if sense * Y[p, r] < -TIE * ds:
            return False
    return True


@nb.njit(**_JIT)
def _put(rec, at, cols):
    """Record basis ``cols`` at ``rec[at : at + 3]``."""
    for c in range(3):
        rec[at + c] = cols[c]


@nb.njit(**_JIT)
def _same(rec, at, cols, n):
    """Whether ``rec[at : at + n]`` holds basis ``cols``."""
    for c in range(n):
        if rec[at + c] != cols[c]:
            return False
    return True


@nb.njit(**_JIT)
def _bounds(M, n, nv, b, lo, hi, unb):
    """:func:`bounds_all` with its own scratch and record."""
    return bounds_all(
        M, n, nv, b, lo, hi, unb, np.empty(BOUNDS_F), np.empty(BOUNDS_I, np.int64),
        np.zeros(WARM_W, np.int64),
    )  # fmt: skip


@nb.njit(**_JIT)
def bounds_all(M, n, nv, b, lo, hi, unb, wf, wi, rec):
    """Least ``lo`` and greatest ``hi`` of ``x_j`` (j < n) over ``{x >= 0 : M x = b}``
    and whether it is unbounded above (``unb``), by every basis; FALLBACK on a close
    call. Records the bases that prove each bound in ``rec`` (``rec[0] = 1`` when every
    bound has one; the caller stores the stop codes): the first found, replaced by the
    basis of the first phalanx's least force wherever that one proves it too (so that
    a warm start has few bases to solve, typically one). ``wf``, ``wi``: scratch of
    :data:`BOUNDS_F` floats and :data:`BOUNDS_I` integers."""
    for j in range(n):
        lo[j], hi[j], unb[j] = np.inf, -np.inf, False
    wi[:BOUNDS_I] = 0
    wf[:21] = 0.0
    cols, ents, got = wi[:3], wi[3:9], wi[9:12]  # got: 1 least, 2 greatest, 4 ray
    Y, B = wf[:21].reshape((3, 7)), wf[21:51].reshape((3, 10))
    rec[0] = 0
    rec[4:WARM_W] = -1
    nb_ = 0
    for a0 in range(nv):
        for a1 in range(a0 + 1 if n > 1 else nv, nv if n > 1 else nv + 1):
            for a2 in range(a1 + 1 if n > 2 else nv, nv if n > 2 else nv + 1):
                cols[0], cols[1], cols[2] = a0, a1, a2
                K, vol = _basis(M, n, nv, b, cols, ents, B, Y)
                if vol <= 1e-13:
                    continue
                if vol <= 1e-9:
                    return FALLBACK
                feas = _feasible(Y, n)
                if feas == 1:
                    nb_ += 1
                    for j in range(n):
                        p = _position(cols, n, j)
                        v = Y[p, 0] if p >= 0 else 0.0
                        lo[j] = min(lo[j], v)
                        hi[j] = max(hi[j], v)
                        at = 4 + 9 * j
                        home = _same(rec, 4, cols, n)  # the first least force's basis
                        if (not got[j] & 1 or home) and (p < 0 or _optimal(Y, n, K, p, 1.0)):
                            _put(rec, at + _LO, cols)
                            got[j] |= 1
                        home = _same(rec, 4, cols, n)
                        if (not got[j] & 2 or home) and p >= 0 and _optimal(Y, n, K, p, -1.0):
                            _put(rec, at + _HI, cols)
                            got[j] |= 2
                elif feas < 0:
                    return FALLBACK
                for r in range(1, K):  # rays: the basis and column e
                    ray, ds = _ray(Y, n, r)
                    if ray == 0:
                        continue
                    if ray < 0:
                        return FALLBACK
                    e = ents[r]
                    for j in range(n):
                        p = _position(cols, n, j)
                        dj = Y[p, r] if p >= 0 else (1.0 if j == e else 0.0)
                        if dj > 1e-9 * ds:
                            unb[j] = True
                            if not got[j] & 4 or _same(rec, 4, cols, n):
                                _put(rec, 4 + 9 * j + _RAY, cols)
                                got[j] |= 4
                        elif dj > 1e-12 * ds:
                            return FALLBACK
    if nb_ == 0:
        return FALLBACK
    complete = 1
    for j in range(n):
        if not got[j] & 1 or not got[j] & (4 if unb[j] else 2):
            complete = 0
    rec[0] = complete
    return SOLVED


@nb.njit(**_JIT)
def bounds_warm(M, n, nv, b, lo, hi, unb, wf, wi, rec):
    """:func:`bounds_all`'s bounds from the bases recorded in ``rec`` alone, each bound
    accepted only with its proof (module docstring); FALLBACK when one lacks it or a
    solved basis holds a close call (as :func:`bounds_all` would find it). Scratch as
    :func:`bounds_all`."""
    for j in range(n):
        lo[j], hi[j], unb[j] = np.inf, -np.inf, False
    wi[:BOUNDS_I] = 0
    wf[:21] = 0.0
    cols, ents, got = wi[:3], wi[3:9], wi[9:12]
    Y, B = wf[:21].reshape((3, 7)), wf[21:51].reshape((3, 10))
    for slot in range(3 * n):  # each recorded basis once, tried for every bound
        at = 4 + 9 * (slot // 3) + 3 * (slot % 3)
        if rec[at] < 0:
            continue
        seen = False
        for prev in range(slot):
            if _same(rec, 4 + 9 * (prev // 3) + 3 * (prev % 3), rec[at : at + 3], n):
                seen = True
        if seen:
            continue
        for c in range(3):
            cols[c] = rec[at + c]
        K, vol = _basis(M, n, nv, b, cols, ents, B, Y)
        if vol <= 1e-9:  # a close call (or dependent columns) here: every basis
            return FALLBACK
        feas = _feasible(Y, n)
        if feas < 0:
            return FALLBACK
        if feas == 1:
            for j in range(n):
                p = _position(cols, n, j)
                v = Y[p, 0] if p >= 0 else 0.0
                if not got[j] & 1 and (p < 0 or _optimal(Y, n, K, p, 1.0)):
                    lo[j] = v
                    got[j] |= 1
                if not got[j] & 2 and p >= 0 and _optimal(Y, n, K, p, -1.0):
                    hi[j] = v
                    got[j] |= 2
        for r in range(1, K):
            ray, ds = _ray(Y, n, r)
            if ray == 0:
                continue
            if ray < 0:
                return FALLBACK
            e = ents[r]
            for j in range(n):
                p = _position(cols, n, j)
                dj = Y[p, r] if p >= 0 else (1.0 if j == e else 0.0)
                if dj > 1e-9 * ds:
                    unb[j] = True
                    got[j] |= 4
                elif dj > 1e-12 * ds:
                    return FALLBACK
    for j in range(n):
        if not got[j] & 1 or not got[j] & 6:
            return FALLBACK
    return SOLVED
