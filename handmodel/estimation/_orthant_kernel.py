"""Private: the compiled Gaussian orthant probabilities of :mod:`handmodel.estimation._orthant`.

The same algorithm, branch for branch and with the same special functions
(:mod:`handmodel.estimation._special_nb`), for one Gaussian of dimension ``k <= 3``
at a time: the Bonferroni shortcut for nearly certain orthants, ``log Phi`` for
``k = 1``, Owen's T for ``k = 2`` (the quadrature where it cancels) and the
conditioned Gauss-Legendre quadrature for ``k = 3`` (its inner probabilities as
``k = 2``'s). ``tests/test_posterior_kernel.py``
compares it with the NumPy path. Imports numba.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

from ._orthant import _LOGW, _LOGX
from ._special_nb import log_ndtr, ndtr, ndtri, owens_t

__all__ = ["log_orthant", "upper_bound"]

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}
_LOGX_C = np.ascontiguousarray(_LOGX)
_LOGW_C = np.ascontiguousarray(_LOGW)


@nb.njit(**_JIT)
def _bivariate(m0, m1, c00, c01, c11):
    """``P(z >= 0)`` of a 2-D Gaussian (``_orthant._bivariate``)."""
    s0, s1 = math.sqrt(c00), math.sqrt(c11)
    h, k = m0 / s0, m1 / s1
    rho = min(max(c01 / (s0 * s1), -1 + 1e-12), 1 - 1e-12)
    if h == 0:
        h = 1e-15
    if k == 0:
        k = 1e-15
    r = math.sqrt(1 - rho * rho)
    beta = 0.0 if h * k > 0 else 0.5
    p = 0.5 * ndtr(h) + 0.5 * ndtr(k)
    p = p - owens_t(h, (k - rho * h) / (h * r)) - owens_t(k, (h - rho * k) / (k * r)) - beta
    return min(max(p, 0.0), 1.0)


@nb.njit(**_JIT)
def _conditioned2(m0, m1, c00, c01, c11):
    """``_orthant._conditioned`` for ``k = 2`` (the pair already in order)."""
    s1 = math.sqrt(c00)
    a = m0 / s1
    head = log_ndtr(a)
    c1 = c01 / s1
    sd = math.sqrt(c11 - c1 * c1)
    top = -np.inf
    inner = np.empty(_LOGX_C.shape[0])
    for q in range(_LOGX_C.shape[0]):
        y = -ndtri(math.exp(min(head + _LOGX_C[q], 0.0)))
        if not math.isfinite(y):
            y = -a
        inner[q] = log_ndtr((m1 + c1 * y) / sd) + _LOGW_C[q]
        top = max(top, inner[q])
    return _log_sum(head, inner, top)


@nb.njit(**_JIT)
def _log_sum(head, inner, top):
    safe = top if math.isfinite(top) else 0.0
    s = 0.0
    for q in range(inner.shape[0]):
        s += math.exp(inner[q] - safe)
    return head + safe + math.log(s)


@nb.njit(**_JIT)
def _log_pair(m0, m1, c00, c01, c11):
    """``log P(z >= 0)`` of a 2-D Gaussian without the shortcut for nearly certain
    orthants (``_orthant._log_orthant`` for ``k = 2``)."""
    if m1 / math.sqrt(c11) < m0 / math.sqrt(c00):  # the most restrictive first
        m0, m1, c00, c11 = m1, m0, c11, c00
    exact = _bivariate(m0, m1, c00, c01, c11)
    if exact <= 1e-10:  # where the closed form cancels: the quadrature
        return _conditioned2(m0, m1, c00, c01, c11)
    return math.log(max(exact, 1e-300))


@nb.njit(**_JIT)
def _conditioned3(mean, cov, inner):
    """``_orthant._conditioned`` for ``k = 3`` (in order); ``inner`` (Q,) scratch."""
    s1 = math.sqrt(cov[0, 0])
    a = mean[0] / s1
    head = log_ndtr(a)
    c1 = cov[1, 0] / s1
    c2 = cov[2, 0] / s1
    top = -np.inf
    Q = _LOGX_C.shape[0]
    for q in range(Q):
        y = -ndtri(math.exp(min(head + _LOGX_C[q], 0.0)))
        if not math.isfinite(y):
            y = -a
        v = _log_pair(
            mean[1] + c1 * y,
            mean[2] + c2 * y,
            cov[1, 1] - c1 * c1,
            cov[1, 2] - c1 * c2,
            cov[2, 2] - c2 * c2,
        )
        inner[q] = v + _LOGW_C[q]
        top = max(top, inner[q])
    return _log_sum(head, inner[:Q], top)


@nb.njit(**_JIT)
def log_orthant(mean, cov, k, om, oc, inner):
    """``log P(z >= 0)``, ``z ~ N(mean[:k], cov[:k, :k])``, ``k <= 3``
    (``_orthant.log_orthant``); ``om`` (3,), ``oc`` (3, 3), ``inner`` (Q,) scratch."""
    if k == 0:
        return 0.0
    if k == 1:
        return log_ndtr(mean[0] / math.sqrt(cov[0, 0]))
    tails = 0.0
    for i in range(k):
        tails += ndtr(-mean[i] / math.sqrt(cov[i, i]))
    if tails < 1e-7:
        return math.log1p(-tails)
    # the most restrictive variable first (a stable sort, as NumPy's for k <= 3)
    order = (0, 1, 2)
    a0 = mean[0] / math.sqrt(cov[0, 0])
    a1 = mean[1] / math.sqrt(cov[1, 1])
    a2 = mean[2] / math.sqrt(cov[2, 2]) if k == 3 else np.inf
    if a1 < a0:
        order = (1, 0, 2)
        a0, a1 = a1, a0
    if a2 < a1:
        order = (order[0], 2, order[1])
        if a2 < a0:
            order = (2, order[0], order[2])
    for i in range(k):
        om[i] = mean[order[i]]
        for j in range(k):
            oc[i, j] = cov[order[i], order[j]]
    if k == 2:
        exact = _bivariate(om[0], om[1], oc[0, 0], oc[0, 1], oc[1, 1])
        if exact <= 1e-10:  # where the closed form cancels: the quadrature
            return _conditioned2(om[0], om[1], oc[0, 0], oc[0, 1], oc[1, 1])
        return math.log(max(exact, 1e-300))
    return _conditioned3(om, oc, inner)


@nb.njit(**_JIT)
def upper_bound(mean, cov, k):
    """The least marginal ``log Phi`` (``_orthant.upper_bound``)."""
    if k == 0:
        return 0.0
    out = np.inf
    for i in range(k):
        v = log_ndtr(mean[i] / math.sqrt(cov[i, i]))
        if v < out:
            out = v
    return out
