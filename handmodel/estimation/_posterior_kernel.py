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
* ``hlogp`` (H,): its log prior probability (the kernel takes the sample-independent
  part of each log weight, :func:`constants`, computed once per batch);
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

from ._orthant_kernel import log_orthant
from ._special_nb import log_ndtr
from .posterior import _PRUNE  # the reference's pruning margin

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}

_LOG2PI = math.log(2.0 * math.pi)
_LOG2 = math.log(2.0)


@nb.njit(**_JIT, inline="always")
def _spd_inverse(M, k, out):
    """``out[:k, :k] = M^-1``; returns ``log det M`` (``_small_spd.spd_inverse``: the
    inverse of the unit-diagonal scaling; the logs of the scales and of its
    determinant as one log of their product)."""
    if k == 1:
        out[0, 0] = 1.0 / M[0, 0]
        return math.log(M[0, 0])
    s0, s1 = 1.0 / math.sqrt(M[0, 0]), 1.0 / math.sqrt(M[1, 1])
    if k == 2:
        r = M[0, 1] * s0 * s1
        det = 1.0 - r * r
        out[0, 0] = (1.0 / det) * s0 * s0
        out[1, 1] = (1.0 / det) * s1 * s1
        out[0, 1] = out[1, 0] = (-r / det) * s0 * s1
        return _log_product(det, M[0, 0] * M[1, 1], M[0, 0], M[1, 1], 1.0)
    s2 = 1.0 / math.sqrt(M[2, 2])
    a, b, c = M[0, 1] * s0 * s1, M[0, 2] * s0 * s2, M[1, 2] * s1 * s2
    c00, c11, c22 = 1.0 - c * c, 1.0 - b * b, 1.0 - a * a
    c01, c02, c12 = b * c - a, a * c - b, a * b - c
    det = c00 + a * c01 + b * c02
    out[0, 0], out[1, 1], out[2, 2] = c00 / det * s0 * s0, c11 / det * s1 * s1, c22 / det * s2 * s2
    out[0, 1] = out[1, 0] = c01 / det * s0 * s1
    out[0, 2] = out[2, 0] = c02 / det * s0 * s2
    out[1, 2] = out[2, 1] = c12 / det * s1 * s2
    return _log_product(det, M[0, 0] * M[1, 1] * M[2, 2], M[0, 0], M[1, 1], M[2, 2])


@nb.njit(**_JIT)
def _log_product(det, scale, m0, m1, m2):
    """``log(det * scale)``, ``scale = m0 m1 m2``: one log, or the sum of the logs where
    the product leaves the floating-point range."""
    v = det * scale
    if 1e-280 < v < 1e280:
        return math.log(v)
    return math.log(det) + math.log(m0) + math.log(m1) + math.log(m2)


@nb.njit(**_JIT)
def constants(hk, hd, hlogp):
    """(H,) the part of each hypothesis' log weight that does not depend on the sample:
    ``k log 2 + log prior - sum log(force_scale^2) / 2``."""
    H = hk.shape[0]
    out = np.empty(H)
    for h in range(H):
        v = 0.0
        for c in range(hk[h]):
            v += math.log(hd[h, c])
        out[h] = hk[h] * _LOG2 + hlogp[h] - 0.5 * v
    return out


@nb.njit(**_JIT)
def scratch(n, P, C, H):
    """The buffers of :func:`weights` for ``n`` joints, ``P`` basis columns, ``C``
    noise components and ``H`` hypotheses (allocated once per block of samples)."""
    return (
        np.empty((n, 3)),
        np.empty((3, 3)),
        np.empty(3),
        np.empty(3),
        np.empty(n),
        np.empty(3),
        np.empty((3, 3)),
        np.empty(16),
        np.empty(C * H),
        np.empty(max(H, 1), np.int64),
        np.empty(max(H, 1)),
        np.empty((n, P)),
    )


@nb.njit(**_JIT, inline="always")
def _gaussian(Bs, tw, h, hk, hidx, hw, hd, A, Lam, cov, mean, b, tmp):
    """The sample-dependent Gaussian part ``-(log det Lambda + quad) / 2`` of
    ``log p(tau | h)`` for one noise component (``Bs`` the basis columns over the
    noise's std); fills ``mean[:k]`` and ``cov[:k, :k]`` (``A`` (n, 3), ``Lam``
    (3, 3), ``b``, ``tmp`` (3,) scratch)."""
    n = tw.shape[0]
    k = hk[h]
    T = hidx.shape[2]
    for c in range(k):
        for i in range(n):
            v = 0.0
            for t in range(T):
                v += hw[h, c, t] * Bs[i, hidx[h, c, t]]
            A[i, c] = v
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
    for c in range(k):
        quad += mean[c] * mean[c] / hd[h, c]
    return -0.5 * (logdet + quad)


@nb.njit(**_JIT, inline="always")
def _least_ratio(mean, cov, k):
    """The least ``mean_i / std_i``: ``log Phi`` of it is the least marginal's
    (``_orthant.upper_bound``; ``log Phi`` increases)."""
    out = np.inf
    for i in range(k):
        v = mean[i] / math.sqrt(cov[i, i])
        if v < out:
            out = v
    return out


@nb.njit(**_JIT)
def weights(B, tau, hk, hidx, hw, hd, hconst, groups, std, logw, lw, mean, cov, ws):
    """Log posterior weights (unnormalised) of every (component, hypothesis) of one
    sample into ``lw`` (C H,), their untruncated Gaussian posteriors into ``mean``
    (C H, 3) and ``cov`` (C H, 3, 3); pruned ones get ``-inf`` (each component is
    pruned against its own best hypothesis, as the reference's). ``hconst``: the
    hypotheses' :func:`constants`; ``ws``: :func:`scratch`."""
    n = tau.shape[0]
    H = hk.shape[0]
    C = std.shape[0]
    P = B.shape[1]
    G = groups.shape[0] - 1
    A, Lam, b, tmp, tw, om, oc, inner, ub, tops, exacts, Bs = ws
    for c in range(C):  # each component pruned on its own, as the reference's
        best = -np.inf
        sum_logstd = 0.0
        ss = 0.0
        for i in range(n):
            tw[i] = tau[i] / std[c, i]
            sum_logstd += math.log(std[c, i])
            ss += tw[i] * tw[i]
            for p in range(P):
                Bs[i, p] = B[i, p] / std[c, i]
        gconst = -0.5 * (n * _LOG2PI + 2 * sum_logstd) + logw[c]
        const = gconst - 0.5 * ss
        for g in range(G):
            top = -1
            top_ub = -np.inf
            for h in range(groups[g], groups[g + 1]):
                j = c * H + h
                k = hk[h]
                if k == 0:
                    lw[j] = const + hconst[h]
                    if lw[j] > best:
                        best = lw[j]
                    continue
                gauss = _gaussian(Bs, tw, h, hk, hidx, hw, hd, A, Lam, cov[j], mean[j], b, tmp)
                lw[j] = gconst + gauss + hconst[h]
                ub[j] = lw[j] + log_ndtr(_least_ratio(mean[j], cov[j], k))
                if ub[j] > top_ub or top < 0:
                    top_ub = ub[j]
                    top = j
            tops[g] = -1
            if top >= 0 and hk[groups[g]] > 0:
                k = hk[top - c * H]
                if k == 1:  # its orthant probability is its bound
                    exacts[g] = ub[top]
                else:
                    exacts[g] = lw[top] + log_orthant(mean[top], cov[top], k, om, oc, inner)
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
                    if hk[h] == 1:
                        lw[j] = ub[j]
                    else:
                        lw[j] = lw[j] + log_orthant(mean[j], cov[j], hk[h], om, oc, inner)
                else:
                    lw[j] = -np.inf  # pruned: less than e^-10 of the best each
