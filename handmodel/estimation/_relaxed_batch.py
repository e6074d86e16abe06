"""Private: the compiled relaxed solver over samples (numba).

:func:`run_parallel` and :func:`run_serial` fit one contact model per sample
(``friction_cone``) or select among candidate models (``located``, the rule of
:func:`handmodel.estimation.located._select`) with the per-model fit of
:mod:`handmodel.estimation._relaxed_kernel`; :func:`stream_step` is one streamed sample
(:mod:`handmodel.estimation.relaxed_stream`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._relaxed_algebra import _JIT
from ._relaxed_bounds import _MARGIN, _span_bound
from ._relaxed_kernel import _GEN as GEN
from ._relaxed_kernel import NOT_CONVERGED, OK, STAGE1, _fit, scratch

__all__ = ["BLOCK", "NOT_CONVERGED", "OK", "run_parallel", "run_serial", "stream_step"]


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
    state,
    warm,
    sq,
):
    """:func:`handmodel.estimation.located._select` at sample ``s``: writes the chosen
    model's wrench and residual; returns ``(status, model index)``. ``state[k]``: model
    ``k``'s stage-1 passive set, the warm start when ``warm``. A model whose columns
    are fewer than the torques and whose span is farther from ``tau`` than ``limit``,
    or as many and a face of whose cone is (by a margin,
    :func:`handmodel.estimation._relaxed_bounds._span_bound`), cannot explain it and is
    not fitted."""
    n, m = tau.shape[0], models.shape[1]
    tn = 0.0
    for i in range(n):
        tn += tau[i] * tau[i]
    reject = limit + _MARGIN * math.sqrt(tn)
    Q, v, Wq = sq[0], sq[1], sq[2]
    # g = -1: the most relaxed model, which contains every other: its stage-1 residual
    # decides first (over the limit, no model explains the sample and its second stage
    # on that stage 1 is the answer); then the groups in order (one call site of the
    # inlined fit for all of them)
    reuse = False
    for g in range(-1, starts.shape[0] - 1):
        lo, hi = (top, top + 1) if g < 0 else (starts[g], starts[g + 1])
        best, best_pen, best_nrm = -1, np.inf, np.inf
        for k in range(lo, hi):
            if (
                g >= 0
                and _span_bound(Na, Nb, T, Fx, s, tau, models[k], anchor, mu, Q, v, Wq) > reject
            ):
                continue
            st, pen, nrm = _fit(
                Na,
                Nb,
                T,
                Fx,
                s,
                tau,
                models[k],
                anchor,
                mu,
                full_rank,
                STAGE1 if g < 0 else limit,
                tw,
                tr,
                sc,
                warm,
                state[k],
                False,
            )
            if st != OK:
                return st, k
            if g < 0:
                reuse = nrm > limit
            elif nrm <= limit and (pen < best_pen or (pen == best_pen and nrm < best_nrm)):
                best, best_pen, best_nrm = k, pen, nrm
                for j in range(m):
                    for a in range(3):
                        wrench[j, a] = tw[j, a]
                for i in range(n):
                    residual[i] = tr[i]
        if best >= 0:
            return OK, best
        if reuse:
            break
    # no model explains the sample (or, by round-off, none below the top): the top's fit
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
        warm,
        state[top],
        reuse,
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
    state,
    warm,
):
    """Samples ``start:stop``: one model (``starts`` empty: ``models[top]`` fitted
    without limit, ``friction_cone``) or the selection of ``located``. ``state``
    (models, p + 1) holds each model's last stage-1 passive set and whether it came
    from a warm start; ``warm`` (2,) bool: warm
    starts from it at the first sample, and at the others (from the sample before)."""
    n, m = tau.shape[1], models.shape[1]
    sc = scratch(n, m)
    tw = np.zeros((m, 3))
    tr = np.zeros(n)
    sq = (np.zeros((n, n)), np.zeros(n), np.zeros((n, n)))
    for s in range(start, stop):
        w = warm[0] if s == start else warm[1]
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
                w,
                state[top],
                False,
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
                state,
                w,
                sq,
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
    warm,
):
    """:func:`_run` over every sample, blocks of :data:`BLOCK` on numba's threads; with
    ``warm``, each sample but a block's first starts from the sample before."""
    N = tau.shape[0]
    blocks = (N + BLOCK - 1) // BLOCK
    flags = np.array([False, warm])
    for b in nb.prange(blocks):
        state = np.zeros((models.shape[0], anchor.shape[0] * GEN + 1), np.bool_)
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
            state,
            flags,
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
    warm,
):
    """:func:`_run` over every sample on the calling thread, in blocks of
    :data:`BLOCK` as :func:`run_parallel` (the same warm starts, the same results)."""
    N = tau.shape[0]
    flags = np.array([False, warm])
    state = np.zeros((models.shape[0], anchor.shape[0] * GEN + 1), np.bool_)
    for b in range((N + BLOCK - 1) // BLOCK):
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
            state,
            flags,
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
    state,
    warm,
):
    """One streamed sample: its columns from ``o``, the solve (warm-started from
    ``state``, the passive sets of the stream's previous sample, when ``warm[0]``), and
    the per-phalanx results as :func:`handmodel.estimation.relaxed.assemble` gives
    them."""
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
        state,
        warm,
    )
    results(wrench, forces, tangential, location)
    return status[0]


@nb.njit(**_JIT)
def results(wrench, forces, tangential, location):
    """Sample 0's per-phalanx results from its (1, m, 3) wrench, as
    :func:`handmodel.estimation.relaxed.assemble` gives them."""
    m = wrench.shape[1]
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
