"""Private: the compiled weights of the ``"auto"`` posterior, one sample at a time (numba).

The same computation as :func:`handmodel.estimation.posterior._fit_chunk` (the NumPy
path, the reference), for one sample: per noise component ``c`` and hypothesis ``h``
the Gaussian evidence of its ``k <= 3`` normal forces (the small SPD precision
inverted in closed form on its unit-diagonal scaling, as
:func:`handmodel.estimation._small_spd.spd_inverse`; the mean refined once; the
quadratic form as the ridge residual), then the orthant probability
(:mod:`handmodel.estimation._orthant_kernel`) of the hypotheses the cheap bound does
not prune, with the reference's pruning rule.

Generic over the prior: a hypothesis is given as arrays, not as prior logic:

* ``hk`` (H,): its number ``k`` of touching phalanges;
* ``hidx``, ``hw`` (H, 3, T): its ``k`` columns, each ``sum_t hw[h, c, t] B[:, hidx[h, c, t]]``
  of the sample's basis columns ``B`` (n, P) [m];
* ``hd`` (H, 3): the prior variances ``force_scale^2`` [N^2] of its normal forces;
* ``hlogp`` (H,): its log prior probability;
* ``groups`` (G + 1,): offsets of the hypothesis groups the pruning works in
  (one group per number of touching phalanges, as the reference's).

The noise is its components' standard deviations ``std`` (C, n) [N m] and log
weights ``logw`` (C,). Imports numba.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

from ._orthant_kernel import log_orthant, upper_bound
from .posterior import _PRUNE  # the reference's pruning margin

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}

_LOG2PI = math.log(2.0 * math.pi)
_LOG2 = math.log(2.0)


@nb.njit(**_JIT)
def _spd_inverse(M, k, out):
    """``out[:k, :k] = M^-1``; returns ``log det M`` (``_small_spd.spd_inverse``)."""
    if k == 1:
        out[0, 0] = 1.0 / M[0, 0]
        return math.log(M[0, 0])
    s0, s1 = 1.0 / math.sqrt(M[0, 0]), 1.0 / math.sqrt(M[1, 1])
    log_scale = math.log(M[0, 0]) + math.log(M[1, 1])
    if k == 2:
        r = M[0, 1] * s0 * s1
        det = 1.0 - r * r
        out[0, 0] = (1.0 / det) * s0 * s0
        out[1, 1] = (1.0 / det) * s1 * s1
        out[0, 1] = out[1, 0] = (-r / det) * s0 * s1
        return math.log(det) + log_scale
    s2 = 1.0 / math.sqrt(M[2, 2])
    log_scale += math.log(M[2, 2])
    a, b, c = M[0, 1] * s0 * s1, M[0, 2] * s0 * s2, M[1, 2] * s1 * s2
    c00, c11, c22 = 1.0 - c * c, 1.0 - b * b, 1.0 - a * a
    c01, c02, c12 = b * c - a, a * c - b, a * b - c
    det = c00 + a * c01 + b * c02
    out[0, 0], out[1, 1], out[2, 2] = c00 / det * s0 * s0, c11 / det * s1 * s1, c22 / det * s2 * s2
    out[0, 1] = out[1, 0] = c01 / det * s0 * s1
    out[0, 2] = out[2, 0] = c02 / det * s0 * s2
    out[1, 2] = out[2, 1] = c12 / det * s1 * s2
    return math.log(det) + log_scale


@nb.njit(**_JIT)
def _gaussian(B, tw, std, gauss, h, hk, hidx, hw, hd, A, Lam, cov, mean, b, tmp):
    """The Gaussian part of ``log p(tau | h)`` for one noise component (``gauss``: its
    normalising constant ``-(n log 2 pi)/2 - sum log std``); fills
    ``mean[:k]`` and ``cov[:k, :k]`` (``A`` (n, 3), ``Lam`` (3, 3), ``b``, ``tmp`` (3,)
    scratch)."""
    n = tw.shape[0]
    k = hk[h]
    T = hidx.shape[2]
    for c in range(k):
        for i in range(n):
            v = 0.0
            for t in range(T):
                v += hw[h, c, t] * B[i, hidx[h, c, t]]
            A[i, c] = v / std[i]
    for c in range(k):
        for e in range(c, k):
            v = 0.0
            for i in range(n):
                v += A[i, c] * A[i, e]
            Lam[c, e] = v
            Lam[e, c] = v
        Lam[c, c] += 1.0 / hd[h, c]
        v = 0.0
        for i in range(n):
            v += A[i, c] * tw[i]
        b[c] = v
    logdet = _spd_inverse(Lam, k, cov)
    for c in range(k):
        v = 0.0
        for e in range(k):
            v += cov[c, e] * b[e]
        mean[c] = v
    for c in range(k):  # one refinement step: b - Lam mean
        v = b[c]
        for e in range(k):
            v -= Lam[c, e] * mean[e]
        tmp[c] = v
    for c in range(k):
        v = 0.0
        for e in range(k):
            v += cov[c, e] * tmp[e]
        mean[c] += v
    quad = 0.0
    for i in range(n):
        r = tw[i]
        for c in range(k):
            r -= A[i, c] * mean[c]
        quad += r * r
    sum_logd = 0.0
    for c in range(k):
        quad += mean[c] * mean[c] / hd[h, c]
        sum_logd += math.log(hd[h, c])
    return gauss - 0.5 * (sum_logd + logdet + quad)


@nb.njit(**_JIT)
def weights(B, tau, hk, hidx, hw, hd, hlogp, groups, std, logw, lw, mean, cov, scratch):
    """Log posterior weights (unnormalised) of every (component, hypothesis) of one
    sample into ``lw`` (C H,), their untruncated Gaussian posteriors into ``mean``
    (C H, 3) and ``cov`` (C H, 3, 3); pruned ones get ``-inf`` (each component is
    pruned against its own best hypothesis, as the reference's). ``scratch`` (C H,)."""
    n = tau.shape[0]
    H = hk.shape[0]
    C = std.shape[0]
    G = groups.shape[0] - 1
    A = np.empty((n, 3))
    Lam = np.empty((3, 3))
    b = np.empty(3)
    tmp = np.empty(3)
    tw = np.empty(n)
    om = np.empty(3)
    oc = np.empty((3, 3))
    inner = np.empty(16)
    ub = scratch
    tops = np.empty(G, np.int64)
    exacts = np.empty(G)
    for c in range(C):  # each component pruned on its own, as the reference's
        best = -np.inf
        sum_logstd = 0.0
        ss = 0.0
        for i in range(n):
            tw[i] = tau[i] / std[c, i]
            sum_logstd += math.log(std[c, i])
            ss += tw[i] * tw[i]
        const = -0.5 * (n * _LOG2PI + 2 * sum_logstd + ss)
        gconst = -0.5 * (n * _LOG2PI + 2 * sum_logstd)
        for g in range(G):
            top = -1
            top_ub = -np.inf
            for h in range(groups[g], groups[g + 1]):
                j = c * H + h
                k = hk[h]
                if k == 0:
                    lw[j] = const + hlogp[h] + logw[c]
                    if lw[j] > best:
                        best = lw[j]
                    continue
                gauss = _gaussian(
                    B, tw, std[c], gconst, h, hk, hidx, hw, hd, A, Lam, cov[j], mean[j], b, tmp
                )
                lw[j] = gauss + k * _LOG2 + hlogp[h] + logw[c]
                ub[j] = lw[j] + upper_bound(mean[j], cov[j], k)
                if ub[j] > top_ub or top < 0:
                    top_ub = ub[j]
                    top = j
            tops[g] = -1
            if top >= 0 and hk[groups[g]] > 0:
                t = log_orthant(mean[top], cov[top], hk[top - c * H], om, oc, inner)
                exacts[g] = lw[top] + t
                tops[g] = top
                if exacts[g] > best:
                    best = exacts[g]
        for g in range(G):
            top = tops[g]
            if top < 0:
                continue
            for h in range(groups[g], groups[g + 1]):
                j = c * H + h
                if j == top:
                    lw[j] = exacts[g]
                elif ub[j] > best - _PRUNE:
                    lw[j] = lw[j] + log_orthant(mean[j], cov[j], hk[h], om, oc, inner)
                else:
                    lw[j] = -np.inf  # pruned: less than e^-10 of the best each
