"""Private: the point estimates of :mod:`handmodel.estimation._point`, compiled (numba).

The same algorithms on one sample's draws, inside the compiled posterior
(:mod:`handmodel.estimation._posterior_draws`), so that the draws need not leave it:
the median as NumPy's (the middle draw, or the mean of the two middle ones), and the
geometric median by Weiszfeld's iterations from the component-wise median with the
reference's iteration count and stopping step (``_point._ITERATIONS``,
``_point._STEP``). Only the order of the sums differs from the NumPy path's, so the
results agree to round-off (``tests/test_posterior_fast.py``). Imports numba.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb

from ._point import _ITERATIONS, _STEP, POINTS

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
def point_into(code, n, t, sorted_n, col, forces, tangential, y, new):
    """The point estimate ``code`` (1: median, 2: geometric median; :data:`CODES`) of
    one sample's draws ``n``, ``t`` (m, S) [N] into ``forces``, ``tangential`` (m,).

    ``sorted_n`` (m, S): each row of ``n`` sorted (the normal medians from it);
    ``col`` (S,), ``y``, ``new`` (2 m,): scratch.
    """
    m, S = n.shape
    for j in range(m):
        forces[j] = median_sorted(sorted_n[j])
        for d in range(S):
            col[d] = t[j, d]
        col.sort()
        tangential[j] = median_sorted(col)
    if code != 2:
        return
    for j in range(m):
        y[j] = forces[j]
        y[m + j] = tangential[j]
    for _ in range(_ITERATIONS):
        for c in range(2 * m):
            new[c] = 0.0
        sw = 0.0
        for d in range(S):
            r = 0.0
            for j in range(m):
                a = n[j, d] - y[j]
                b = t[j, d] - y[m + j]
                r += a * a + b * b
            w = 1.0 / math.sqrt(max(r, 1e-24))
            sw += w
            for j in range(m):
                new[j] += w * n[j, d]
                new[m + j] += w * t[j, d]
        step = 0.0
        for c in range(2 * m):
            v = new[c] / sw
            step = max(step, abs(v - y[c]))
            y[c] = v
        if step < _STEP:
            break
    for j in range(m):
        forces[j] = y[j]
        tangential[j] = y[m + j]
