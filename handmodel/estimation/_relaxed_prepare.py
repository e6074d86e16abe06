"""Private: the relaxed estimators' per-sample problem in compiled code (numba).

What :meth:`ContactEstimator.build` and
:class:`~handmodel.estimation._relaxed_columns.PlanarColumns` compute with NumPy for a
``friction_cone`` or ``located`` estimate, sample by sample in one pass: the first
stages of the fused ``"paper"`` kernel (:func:`handmodel.estimation._paper_kernel._make_finger`
stopped after the condition number: the chain's features, the contact map ``A``,
gravity, the elastic field, ``tau = r f - E - G``, the joint-limit test and the stop
codes), then the palmar-surface columns as the product of those features with the
fixed matrix of :class:`PlanarColumns` (its layout: ``Na``, ``Nb``, ``T`` as products
of two factors, then the segment ends, normals and tangents), and the paper's contact
directions. :func:`prepare_batch` fills (N, ...) arrays on numba's threads;
:func:`stream_step` is one streamed sample: the same, then the compiled solve of
:mod:`handmodel.estimation._relaxed_batch` and the per-phalanx results, in one call.

Arrays of one finger (``n`` coordinates, ``m == n`` phalanges, the paper kernel's
square maps): ``q`` (N, n) [rad], ``f`` (N,) [N], ``g`` as the paper kernel takes it;
``Fx``, ``Na``, ``Nb``, ``T`` (N, n, m) [m]; ``vec`` (N, 6, m, 3): segment starts and
ends [m] (base frame), palmar normals, segment tangents, the paper's contact points
[m] and directions; ``G`` (N, n) gravity's generalised force [N m] (zeros without);
``ok`` (N,) within the URDF limits; ``bad`` (N,) a posture beyond ``MAX_ANGLE`` or
torques whose squared norm overflows (the NumPy path decides those).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._paper_kernel import SUB, _make_finger, stage_scratch
from ._relaxed_algebra import _JIT
from ._relaxed_batch import _run, results
from ._stop_bounds import WARM_W

__all__ = ["BAD_INPUT", "prepare_batch", "stream_step"]

#: The paper kernel's stages 1-5 (features to condition number), for one finger.
_STAGES = _make_finger(0, upto=5)

#: :func:`stream_step`'s status when ``q``, ``f`` or ``g`` is not finite.
BAD_INPUT = -1
#: :func:`stream_step`'s status when the sample is for the NumPy path (``bad``).
REDO = -2


@nb.njit(**_JIT)
def _scratch(sizes, w):
    """The paper kernel's scratch for stage blocks of ``w`` samples (as its ``_block``);
    the stop solver's warm rows unused here."""
    return stage_scratch(sizes, w, np.full((1, WARM_W), -1, np.int64))


@nb.njit(**_JIT)
def _prepare(
    s0, s1, n, q, f, g, E_in, H, HF, IP, FP, gmode, out, scr, M, o, Fx, Na, Nb, T, vec, G, ok, bad
):
    """Samples ``s0 <= s < s1`` (at most one stage block): the paper stages into
    ``out`` (``tau``, ``at_limit``, ``condition``), then ``Fx``, the surface columns,
    ``vec``, ``ok`` and ``bad`` at rows ``s``."""
    _STAGES(s0, s1, 0, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)
    F, b, wb, fb = scr[0], scr[3], scr[6], scr[7]
    m = n
    nm = n * m
    K, C = M.shape[0], M.shape[1]
    gcol = 4 * nm + 6 * m  # the rows of S^T g in the scratch (the paper kernel's layout)
    for u in range(s1 - s0):
        s = s0 + u
        for i in range(n):
            for k in range(m):
                Fx[s, i, k] = b[i * m + k, u]
        for c in range(C):
            acc = 0.0
            for r in range(K):
                acc += F[r, u] * M[r, c]
            o[c] = acc
        for i in range(n):
            for k in range(m):
                j = i * m + k
                Na[s, i, k] = o[j] * o[2 * nm + j] + o[nm + j] * o[3 * nm + j]
                e = 4 * nm
                Nb[s, i, k] = o[e + j] * o[e + 2 * nm + j] + o[e + nm + j] * o[e + 3 * nm + j]
                e = 8 * nm
                T[s, i, k] = o[e + j] * o[e + 2 * nm + j] + o[e + nm + j] * o[e + 3 * nm + j]
        e = 12 * nm
        for i in range(n):
            G[s, i] = b[gcol + i, u] if gmode != 0 else 0.0
        for v in range(6):
            for k in range(m):
                for a in range(3):
                    vec[s, v, k, a] = o[e + 3 * (v * m + k) + a]
        ok[s] = fb[1, u]
        bad[s] = fb[0, u] or not math.isfinite(wb[0, u])


@nb.njit(parallel=True, **_JIT)
def prepare_batch(
    q, f, g, E_in, H, HF, IP, FP, gmode, sizes, M, out, Fx, Na, Nb, T, vec, G, ok, bad
):
    """:func:`_prepare` over every sample, blocks of the paper kernel's ``SUB``
    samples on numba's threads; returns the number of ``bad`` samples."""
    N, n = q.shape[0], q.shape[1]
    blocks = (N + SUB - 1) // SUB
    for blk in nb.prange(blocks):
        s0, s1 = blk * SUB, min(N, (blk + 1) * SUB)
        scr = _scratch(sizes, SUB)
        o = np.empty(M.shape[1])
        _prepare(
            s0,
            s1,
            n,
            q,
            f,
            g,
            E_in,
            H,
            HF,
            IP,
            FP,
            gmode,
            out,
            scr,
            M,
            o,
            Fx,
            Na,
            Nb,
            T,
            vec,
            G,
            ok,
            bad,
        )
    count = 0
    for s in range(N):
        count += bad[s]
    return count


@nb.njit(**_JIT)
def stream_step(
    q, f, g, E_in, H, HF, IP, FP, gmode, out, scr, M, o, Fx, Na, Nb, T, vec, G, ok, bad,
    r, tolerance, models, starts, top, anchor, mu, full_rank, limits, wrench, residual,
    chosen, status, forces, tangential, location, state, warm,
):  # fmt: skip
    """One streamed sample (row 0 of every array): its problem as :func:`_prepare`,
    ``limits[0]`` as :func:`handmodel.estimation.located.solve_located` sets it from
    ``tolerance`` (``< 0``: ``friction_cone``, no limit) and the moment arms ``r``
    [m], the solve of :func:`handmodel.estimation._relaxed_batch._run` (warm-started
    from ``state`` when ``warm[0]``) and the per-phalanx results as
    :func:`handmodel.estimation.relaxed.assemble` gives them. Returns the solve's
    status, :data:`BAD_INPUT` (nothing written) or :data:`REDO` (problem written,
    not solved)."""
    n = q.shape[1]
    fin = math.isfinite(f[0])
    for i in range(n):
        fin = fin and math.isfinite(q[0, i])
    if gmode == 3:
        for c in range(g.shape[1]):
            fin = fin and math.isfinite(g[0, c])
    if not fin:
        return BAD_INPUT
    _prepare(
        0,
        1,
        n,
        q,
        f,
        g,
        E_in,
        H,
        HF,
        IP,
        FP,
        gmode,
        out,
        scr,
        M,
        o,
        Fx,
        Na,
        Nb,
        T,
        vec,
        G,
        ok,
        bad,
    )
    if bad[0]:
        return REDO
    tau = out[3]
    if tolerance >= 0.0:
        tn, sn = 0.0, 0.0
        for i in range(n):
            tn += tau[0, i] * tau[0, i]
            x = r[i] * f[0]
            sn += x * x
        limits[0] = tolerance * max(math.sqrt(tn), math.sqrt(sn)) + 1e-12
    _run(
        Na, Nb, T, Fx, tau, models, starts, top, anchor, mu, full_rank, limits, 0, 1,
        wrench, residual, chosen, status, state, warm,
    )  # fmt: skip
    results(wrench, forces, tangential, location)
    return status[0]
