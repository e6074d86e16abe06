"""Private: the compiled relaxed solver over samples (numba).

:func:`run_parallel` and :func:`run_serial` fit one contact model per sample
(``friction_cone``) or select among candidate models (``located``, the rule of
:func:`handmodel.estimation.located._select`) with the per-model fit of
:mod:`handmodel.estimation._relaxed_kernel`; :func:`stream_step` is one streamed sample
(:mod:`handmodel.estimation.relaxed_stream`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._relaxed_algebra import _JIT
from ._relaxed_kernel import NOT_CONVERGED, OK, _fit, scratch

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
