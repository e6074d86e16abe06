"""Private: the compiled draws of the ``"auto"`` posterior and its loop over samples (numba).

Per sample, after the weights (:func:`handmodel.estimation._posterior_kernel.weights`),
the same steps as :func:`handmodel.estimation.posterior._chunk_posterior`: the
normaliser (``log_evidence``), the posterior mass of each contact subset, the ``top``
most probable hypotheses (here in decreasing weight: a deterministic order), and
``draws`` draws: a hypothesis by weight among them, then its Gaussian truncated to
``n >= 0``, exactly by rejection (up to ``1 + _RETRIES`` Gaussian draws for two or
three forces), else (the reference's ``_SWEEPS`` Gibbs sweeps from the projected draw
for every such draw) one Gibbs chain per hypothesis and sample, run ``_SWEEPS`` sweeps
from its first projected draw, then ``_THIN`` sweeps for each further draw that
rejection does not take (for one force, whose conditional is its exact law, one
inversion). The law is the same; the chain's draws are correlated, so their Monte
Carlo error is somewhat larger than independent draws' (a few draws per sample need
the chain on the held-out grasps). The draws are reduced in place to the posterior
means, the moments on the basis columns, the credible interval (NumPy's linear
quantile) and the point estimate (:mod:`handmodel.estimation._point_kernel`: the
median and the geometric median as :mod:`handmodel.estimation._point`'s, so the draws
never leave the kernel).

The random numbers are not NumPy's: a SplitMix64 stream per sample, seeded by
``seed`` and the bits of the sample's torques (so a sample's draws repeat and do not
depend on its batch); Box and Muller's pairs for Gaussians.
The draws therefore differ from the NumPy path's; their law is the same
(``tests/test_posterior_kernel.py`` compares the two statistically). Imports numba.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np

from ._point_kernel import point_into
from ._posterior_kernel import constants, scratch, weights
from ._special_nb import ndtr, ndtri
from .posterior import _SWEEPS

_JIT: dict[str, Any] = {"cache": True, "error_model": "numpy", "nogil": True}
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
#: Samples per parallel block.
BLOCK = 32
#: Gibbs sweeps between two draws of one chain (after its first :data:`_SWEEPS`).
_THIN = 5
#: Further Gaussian draws a draw of two or three forces takes before the Gibbs chain:
#: the first in the orthant is an exact draw of the truncated law (rejection), so
#: the chain runs only where the orthant is improbable.
_RETRIES = 8


@nb.njit(**_JIT, inline="always")
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@nb.njit(**_JIT)
def _seed(seed, tau, state):
    """The stream of a sample: ``seed`` and every bit of its torques."""
    h = _mix(np.uint64(seed) + _GOLDEN)
    bits = tau.view(np.uint64)
    for i in range(bits.shape[0]):
        h = _mix(h ^ bits[i]) + _GOLDEN
    state[0] = h


@nb.njit(**_JIT, inline="always")
def _uniform(state):
    """A uniform number in (0, 1)."""
    state[0] += _GOLDEN
    return (float(_mix(state[0]) >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16


@nb.njit(**_JIT)
def _truncated_1d(mu, sigma, U):
    """``N(mu, sigma^2)`` restricted to ``[0, inf)`` at the uniform ``U``
    (``posterior._truncated_1d``)."""
    a = -mu / sigma
    tail = ndtr(-a)
    z = -ndtri(U * tail) if U * tail > 0 else np.inf
    if not math.isfinite(z) or tail < 1e-300:
        af = max(a, 1e-300)
        z = af - math.log(U) / af
    return max(mu + sigma * z, 0.0)


@nb.njit(**_JIT)
def _factor(cov, k, L, P):
    """Cholesky factor ``L`` and inverse ``P`` of ``cov + jitter`` (``k <= 3``)."""
    jit = 0.0
    for i in range(k):
        jit = max(jit, abs(cov[i, i]))
    jit = 1e-14 * max(jit, 1e-300)
    for i in range(k):
        for j in range(k):
            L[i, j] = 0.0
    for j in range(k):
        s = cov[j, j] + jit
        for t in range(j):
            s -= L[j, t] * L[j, t]
        L[j, j] = math.sqrt(max(s, 1e-300))
        for i in range(j + 1, k):
            s = cov[i, j]
            for t in range(j):
                s -= L[i, t] * L[j, t]
            L[i, j] = s / L[j, j]
    # P = L^-T L^-1 through the inverse of the triangular factor
    Li = np.zeros((3, 3))
    for i in range(k):
        Li[i, i] = 1.0 / L[i, i]
        for j in range(i):
            s = 0.0
            for t in range(j, i):
                s -= L[i, t] * Li[t, j]
            Li[i, j] = s / L[i, i]
    for i in range(k):
        for j in range(k):
            s = 0.0
            for t in range(max(i, j), k):
                s += Li[t, i] * Li[t, j]
            P[i, j] = s


@nb.njit(**_JIT, inline="always")
def _normal(state, spare):
    """A standard normal number (Box and Muller's pairs; ``spare`` (2,) keeps the
    second of a pair)."""
    if spare[1] != 0.0:
        spare[1] = 0.0
        return spare[0]
    r = math.sqrt(-2.0 * math.log(_uniform(state)))
    t = 2.0 * math.pi * _uniform(state)
    spare[0] = r * math.sin(t)
    spare[1] = 1.0
    return r * math.cos(t)


@nb.njit(**_JIT)
def _sweeps(mean, P, k, state, x, count):
    """``count`` Gibbs sweeps of ``N(mean, P^-1)`` restricted to ``x >= 0`` from ``x``."""
    for _ in range(count):
        for i in range(k):
            v = 1.0 / P[i, i]
            s = 0.0
            for j in range(k):
                if j != i:
                    s += P[i, j] * (x[j] - mean[j])
            x[i] = _truncated_1d(mean[i] - v * s, math.sqrt(v), 1.0 - _uniform(state))


@nb.njit(**_JIT, inline="always")
def _draw(means, h, Ls, Ps, p, k, state, spare, x, chains, started):
    """One draw of ``N(means[h], Ls[p] Ls[p]^T)`` restricted to ``x >= 0`` into
    ``x[:k]``: the first of up to ``1 + _RETRIES`` Gaussian draws that lands in the
    orthant (exact: rejection), else the next state of the hypothesis's Gibbs chain
    ``chains[p]`` (``started[p]``: whether it has run its :data:`_SWEEPS` sweeps from
    a projected draw; then :data:`_THIN` sweeps a draw). Indices rather than views: no
    reference counting in the loop of draws."""
    for _ in range(1 + _RETRIES):
        bad = False
        for i in range(k):
            x[i] = _normal(state, spare)
        for i in range(k - 1, -1, -1):
            v = means[h, i]
            for j in range(i + 1):
                v += Ls[p, i, j] * x[j]
            x[i] = v
            bad = bad or v < 0
        if not bad:
            return
        if k == 1:
            break  # one exact draw by inversion instead
    _rejected(means[h], Ps[p], k, state, x, chains[p], started, p)


@nb.njit(**_JIT)
def _rejected(mean, P, k, state, x, chain, started, p):
    """:func:`_draw` where the Gaussian draw ``x`` left the orthant."""
    if k == 1:  # its conditional is its law: one exact draw
        x[0] = _truncated_1d(mean[0], math.sqrt(1.0 / P[0, 0]), 1.0 - _uniform(state))
        return
    if not started[p]:
        for i in range(k):
            chain[i] = max(x[i], 0.0)
        _sweeps(mean, P, k, state, chain, _SWEEPS)
        started[p] = True
    else:
        _sweeps(mean, P, k, state, chain, _THIN)
    for i in range(k):
        x[i] = chain[i]


@nb.njit(**_JIT)
def _quantile(a, q):
    """NumPy's linear quantile ``q`` of the sorted ``a``."""
    pos = q * (a.shape[0] - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, a.shape[0] - 1)
    t = pos - lo
    d = a[hi] - a[lo]
    return a[hi] - d * (1 - t) if t >= 0.5 else a[lo] + d * t


@nb.njit(**_JIT)
def _sample(lw, mean, cov, H, hk, hidx, hw, hmember, hmask, top, S, state, opts, out, sc):
    """Normalise, then draw and reduce one sample (``out``: its output rows)."""
    forces, tangential, moments, interval, subsets = out[0], out[1], out[2], out[3], out[4]
    qlo, qhi, code = opts[3], opts[4], int(opts[5])
    nbuf, tbuf, srt, Ls, Ps, done, x, spare, col, chains, started, w, idx, y, new, key, hof = sc
    HC = lw.shape[0]
    m = forces.shape[0]
    mx = -np.inf
    for j in range(HC):
        mx = max(mx, lw[j])
    tot = 0.0
    for j in range(HC):
        tot += math.exp(lw[j] - mx)
    logz = mx + math.log(tot)
    live = 0  # the hypotheses of weight > 0, first in idx
    for j in range(HC):
        w[j] = math.exp(lw[j] - logz)
        subsets[hmask[hof[j]]] += w[j]
        if w[j] > 0:
            idx[live] = j
            live += 1
    if live == 0:  # no finite weight (torques out of range): the hypotheses in order
        for j in range(HC):
            idx[j] = j
        live = HC
    K = min(top, live)
    _top_by_weight(w, idx, live, K, key)
    mass = 0.0
    for i in range(K):
        mass += w[idx[i]]
    cum = np.empty(K)
    acc = 0.0
    for i in range(K):
        acc += w[idx[i]] / mass
        cum[i] = acc
        done[i] = False
        started[i] = False
    T = hidx.shape[2]
    for d in range(S):
        for j in range(m):
            nbuf[j, d] = 0.0
            tbuf[j, d] = 0.0
        u = _uniform(state)
        pick = 0  # the first cum >= u, scanned from the most probable (few steps)
        while pick < K - 1 and cum[pick] < u:
            pick += 1
        j = idx[pick]
        h = hof[j]
        k = hk[h]
        if k == 0:
            continue
        if not done[pick]:
            _factor(cov[j], k, Ls[pick], Ps[pick])
            done[pick] = True
        _draw(mean, j, Ls, Ps, pick, k, state, spare, x, chains, started)
        for c in range(k):
            nbuf[hmember[h, c], d] = x[c]
            tbuf[hmember[h, c], d] = hw[h, c, T - 1] * x[c]  # gamma n
            for t in range(T):
                moments[hidx[h, c, t]] += hw[h, c, t] * x[c]
    for p in range(moments.shape[0]):
        moments[p] /= S
    for j in range(m):
        s = 0.0
        zeros = 0
        row = srt[j]
        for d in range(S):
            v = nbuf[j, d]
            s += v
            if v > 0:
                row[S - 1 - (d - zeros)] = v  # the positive draws from the end
            else:
                row[zeros] = 0.0
                zeros += 1
        forces[j] = s / S
        tangential[j] = moments[2 * m + j]  # E[gamma n]
        row[zeros:].sort()
        interval[j, 0] = _quantile(row, qlo)
        interval[j, 1] = _quantile(row, qhi)
    if code > 0:
        point_into(code, nbuf, tbuf, srt, col, forces, tangential, y, new)
    return logz, mass


@nb.njit(**_JIT)
def _top_by_weight(w, idx, live, K, key):
    """Order ``idx[:live]`` by decreasing weight, ties by index (a stable sort of
    ``-w``), so that its first ``K`` are the most probable; ``key`` (C H,) scratch."""
    for i in range(live):
        key[i] = -w[idx[i]]
    order = np.argsort(key[:live], kind="mergesort")
    for i in range(K):
        key[i] = idx[order[i]]
    for i in range(K):
        idx[i] = int(key[i])


@nb.njit(**_JIT)
def _run(B, tau, hyp, std, logw, opts, outs, lo, hi):
    """Samples ``lo:hi``: weights, normaliser, draws, reductions."""
    hk, hidx, hw, hd, hlogp, groups, hmember, hmask = hyp
    draws, top, seed = opts[0], opts[1], opts[2]
    forces, tangential, moments, interval, subsets, logz, mass = outs
    H = hk.shape[0]
    C = std.shape[0]
    S = int(draws)
    K = min(int(top), C * H)
    m = forces.shape[1]
    lw = np.empty(C * H)
    mean = np.zeros((C * H, 3))
    cov = np.zeros((C * H, 3, 3))
    ws = scratch(tau.shape[1], B.shape[2], C, H)
    hconst = constants(hk, hd, hlogp)
    state = np.zeros(1, np.uint64)
    sc = (
        np.zeros((m, S)),
        np.zeros((m, S)),
        np.zeros((m, S)),
        np.zeros((K, 3, 3)),
        np.zeros((K, 3, 3)),
        np.zeros(K, np.bool_),
        np.zeros(3),
        np.zeros(2),
        np.zeros(S),
        np.zeros((K, 3)),
        np.zeros(K, np.bool_),
        np.zeros(C * H),
        np.zeros(C * H, np.int64),
        np.zeros(2 * m),
        np.zeros(S),
        np.zeros(C * H),
        np.arange(C * H) % H,  # the hypothesis of each (component, hypothesis)
    )
    for s in range(lo, hi):
        weights(B[s], tau[s], hk, hidx, hw, hd, hconst, groups, std, logw, lw, mean, cov, ws)
        subsets[s, :] = 0.0
        moments[s, :] = 0.0
        _seed(int(seed), tau[s], state)
        sc[7][1] = 0.0  # no spare normal across samples
        out = (forces[s], tangential[s], moments[s], interval[s], subsets[s])
        logz[s], mass[s] = _sample(
            lw, mean, cov, H, hk, hidx, hw, hmember, hmask, K, S, state, opts, out, sc
        )


@nb.njit(**_JIT)
def run_serial(B, tau, hyp, std, logw, opts, outs):
    """Every sample on the calling thread (one sample: a stream)."""
    _run(B, tau, hyp, std, logw, opts, outs, 0, tau.shape[0])


@nb.njit(**{**_JIT, "parallel": True})
def run_parallel(B, tau, hyp, std, logw, opts, outs):
    """Every sample, blocks of :data:`BLOCK` on numba's threads."""
    N = tau.shape[0]
    blocks = (N + BLOCK - 1) // BLOCK
    for b in nb.prange(blocks):
        _run(B, tau, hyp, std, logw, opts, outs, b * BLOCK, min(N, (b + 1) * BLOCK))
