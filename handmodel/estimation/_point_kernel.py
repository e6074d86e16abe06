"""Private: the point estimates of :mod:`handmodel.estimation._point`, compiled (numba).

The same algorithms on one sample's draws, inside the compiled posterior
(:mod:`handmodel.estimation._posterior_draws`), so that the draws need not leave it:
the median as NumPy's (the middle draw, or the mean of the two middle ones), and the
geometric median (and the ``"relative"`` estimate, its weighted form) by Weiszfeld's
iterations from the component-wise median with the reference's iteration count and
stopping step (``_point._ITERATIONS``, ``_point._STEP``). Only the order of the sums
differs from the NumPy path's, so the results agree to round-off
(``tests/test_posterior_fast.py``). Imports numba.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb

from ._point import _ITERATIONS, _STEP, POINTS, RELATIVE_FLOOR

__all__ = ["CODES", "median_sorted", "point_into"]

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}

#: The kernels' code of each point estimate (the index in ``_point.POINTS``).
CODES = {name: i for i, name in enumerate(POINTS)}


@nb.njit(**_JIT)
def median_sorted(a):
    """The median of the sorted ``a`` (S,) as ``numpy.median``."""
    S = a.shape[0]
    h = S // 2
    if S % 2:
        return a[h]
    return (a[h - 1] + a[h]) / 2.0


@nb.njit(**_JIT)
def _median_of_row(t, col):
    """The median of ``t`` (S,) as ``numpy.median``: only its nonzero values sorted
    (``col`` (S,) scratch), its zeros (the draws where the phalanx does not touch)
    counted between the negative and the positive ones."""
    S = t.shape[0]
    nz = 0
    for d in range(S):
        if t[d] != 0.0:
            col[nz] = t[d]
            nz += 1
    srt = col[:nz]
    srt.sort()
    neg = 0
    while neg < nz and srt[neg] < 0.0:
        neg += 1
    zeros = S - nz
    h = S // 2
    if S % 2:
        return _order(srt, neg, zeros, h)
    return (_order(srt, neg, zeros, h - 1) + _order(srt, neg, zeros, h)) / 2.0


@nb.njit(**_JIT)
def _order(srt, neg, zeros, r):
    """The ``r``-th smallest of the sorted nonzero values ``srt`` (``neg`` of them
    negative) and ``zeros`` zeros."""
    if r < neg:
        return srt[r]
    if r < neg + zeros:
        return 0.0
    return srt[r - zeros]


@nb.njit(**{**_JIT, "fastmath": {"reassoc", "contract"}})
def _weiszfeld(n, t, y, w, v):
    """One Weiszfeld step from ``y`` (2 m,) over the draws ``n``, ``t`` (m, S) weighted
    by ``v`` (S,), into ``y``; returns the largest change of a component [N]. Loops over
    the draws innermost (vectorised; the sums reassociated: round-off only)."""
    m, S = n.shape
    for d in range(S):
        w[d] = 0.0
    for j in range(m):
        yn, yt = y[j], y[m + j]
        for d in range(S):
            a = n[j, d] - yn
            b = t[j, d] - yt
            w[d] += a * a + b * b
    sw = 0.0
    for d in range(S):
        w[d] = v[d] / math.sqrt(max(w[d], 1e-24))
        sw += w[d]
    step = 0.0
    for j in range(m):
        sn, st = 0.0, 0.0
        for d in range(S):
            sn += w[d] * n[j, d]
            st += w[d] * t[j, d]
        vn, vt = sn / sw, st / sw
        step = max(step, abs(vn - y[j]), abs(vt - y[m + j]))
        y[j], y[m + j] = vn, vt
    return step


@nb.njit(**_JIT)
def point_into(code, n, t, sorted_n, col, forces, tangential, y, w):
    """The point estimate ``code`` (1: median, 2: geometric median, 3: relative;
    :data:`CODES`) of one sample's draws ``n``, ``t`` (m, S) [N] into ``forces``,
    ``tangential`` (m,).

    ``sorted_n`` (m, S): each row of ``n`` sorted (the normal medians from it);
    ``col``, ``w`` (S,), ``y`` (2 m,): scratch.
    """
    m = n.shape[0]
    for j in range(m):
        forces[j] = median_sorted(sorted_n[j])
        tangential[j] = _median_of_row(t[j], col)
    if code < 2:
        return
    S = n.shape[1]
    v = col  # the draws' weights (the medians are done with the scratch)
    total = 0.0
    for d in range(S):
        v[d] = 1.0
    if code == 3:  # 1 / |F| above the floor, 0 below (as _point.point_estimate)
        for d in range(S):
            size = 0.0
            for j in range(m):
                size += n[j, d] * n[j, d] + t[j, d] * t[j, d]
            size = math.sqrt(size)
            v[d] = 1.0 / max(size, RELATIVE_FLOOR) if size > RELATIVE_FLOOR else 0.0
            total += v[d]
        if total <= 0.0:  # no draw above the floor: the geometric median
            for d in range(S):
                v[d] = 1.0
    for j in range(m):
        y[j] = forces[j]
        y[m + j] = tangential[j]
    for _ in range(_ITERATIONS):
        if _weiszfeld(n, t, y, w, v) < _STEP:
            break
    for j in range(m):
        forces[j] = y[j]
        tangential[j] = y[m + j]
