"""Private: the compiled (numba) kernel of the fused ``"paper"`` estimate.

Imported only by :mod:`handmodel.estimation.fused` when numba is installed; every
function mirrors, operation for operation, the NumPy path it replaces (the compiled
planar chain's features and coefficient products, the elastic fields, ``tau``, the
closed-form condition numbers of :mod:`handmodel._linalg`, triangular substitution,
limits, stops and flags), so that both agree to round-off. One call evaluates several
fingers (a hand) sample by sample; each finger's parameters are packed by
:mod:`handmodel.estimation._paper_pack` into one integer and one float array, described
by a header row per finger (the ``H_*`` and ``HF_*`` column indices below). Arrays and
units: see :mod:`handmodel.estimation.fused`.

Layout: samples run in parallel blocks of :data:`BLOCK`, and within a block in stage
blocks of :data:`SUB` samples, stage by stage, each stage a loop over the samples of one
scratch row (structure of arrays: a finger's coordinates transposed, the features, the
map's and gravity's columns, the elastic torques, the limit flags), so that the loops
vectorise (the sines, cosines and tanh of :mod:`._kernel_math` are straight-line
arithmetic for that); the condition number (:mod:`._kernel_condition`), the triangular
solve, the flags and the stops then run sample by sample.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._kernel_condition import condition as _condition
from ._kernel_math import nonneg as _nonneg
from ._kernel_math import sincos as _sincos
from ._kernel_math import tanh as _tanh
from ._stop_kernel import JIT as _JIT
from ._stop_kernel import SOLVED, STOP_F, STOP_I, WARM_W, stop_sample

#: Elastic field kinds understood by the kernel.
ELASTIC_NONE, ELASTIC_LIGAMENT, ELASTIC_LINEAR, ELASTIC_GIVEN = 0, 1, 2, 3

#: Columns of the integer header (one row per finger).
(H_N, H_M, H_NI, H_L, H_NCOL, H_NJ, H_EKIND, H_UPPER, H_QOFF, H_MOFF, H_INC, H_STEPS,
 H_COLPTR, H_ROWS, H_VALS, H_E, H_ST, H_C0, H_LO, H_HI, H_QLO, H_AOFF,
 H_WIDTH) = range(23)  # fmt: skip
#: Columns of the float header: ligament ``ks`` [1/rad], ``max_condition``,
#: ``clip_tol`` [N], ``MAX_ANGLE`` [rad].
HF_KS, HF_MAXCOND, HF_CLIP, HF_MAXANG, HF_WIDTH = range(5)

#: Bits of the per-finger ``flag`` output: redo by the NumPy path; beyond a stop; at a
#: stop, solved here (:func:`._stop_kernel.stop_sample`: ``reaction``, ``lower``,
#: ``upper`` and ``determined`` written).
REDO, FAR, STOP = 1, 2, 4
#: Largest condition number of a map whose stops are solved here (the NumPy path's
#: rank decisions stay clear of it).
STOP_MAXCOND = 1e8

#: Residuals whose largest entry is at most this [N m] have a finite 2-norm (n < 4e8).
NORM_SAFE = 1e300

#: Samples per parallel block (scratch buffers are allocated once per block).
BLOCK = 1024
#: Samples evaluated together, stage by stage (features, columns: one scratch column
#: per sample), within a block.
SUB = 64


# Scratch rows are indexed in two dimensions (``b[j, u]``), not taken as row views: a
# view costs a reference count update, which a one-sample step would pay per row.


@nb.njit(**_JIT)
def _transpose(q, s0, s1, qo, n, qb):
    """``qb[i, s - s0] = q[s, qo + i]``: a finger's coordinates, one row per coordinate."""
    for i in range(n):
        for s in range(s0, s1):
            qb[i, s - s0] = q[s, qo + i]


@nb.njit(**_JIT)
def _features(qb, ns, n, nI, L, o_inc, o_steps, IP, FP, F, ci, si):
    """Features ``[1, cos(phi), sin(phi)]`` of ``ns`` samples ``qb[:, u]`` [rad] by angle
    addition over the increments (:meth:`PlanarChain.features`) into ``F[:, u]``; ``ci``,
    ``si`` the increments' cosines and sines, also one column per sample (every loop
    over the samples innermost: they vectorise)."""
    for u in range(ns):
        F[0, u] = 1.0
    for k in range(nI):
        for u in range(ns):
            ci[k, u] = 0.0
        for j in range(n):
            w = FP[o_inc + k * n + j]
            for u in range(ns):
                ci[k, u] += w * qb[j, u]
        for u in range(ns):
            ci[k, u], si[k, u] = _sincos(ci[k, u])
    for st in range(L):
        lvl, p, k = IP[o_steps + 3 * st], IP[o_steps + 3 * st + 1], IP[o_steps + 3 * st + 2]
        if p == 0:
            for u in range(ns):
                F[lvl, u] = ci[k, u]
                F[L + lvl, u] = si[k, u]
        else:
            for u in range(ns):
                cp, sp = F[p, u], F[L + p, u]
                F[lvl, u] = cp * ci[k, u] - sp * si[k, u]
                F[L + lvl, u] = sp * ci[k, u] + cp * si[k, u]


@nb.njit(**_JIT)
def _columns(j0, j1, o_cp, o_rows, o_vals, IP, FP, F, b, ns):
    """Output columns ``j0 <= j < j1`` of ``ns`` samples: sparse dot products of the
    coefficients and the features, ``b[j, u] = sum_t vals[t] F[rows[t], u]`` (one
    contiguous loop over the samples per non-zero, which vectorises)."""
    if ns == 1:  # one sample (a stream step): no loop over the samples to set up
        for j in range(j0, j1):
            acc = 0.0
            for t in range(IP[o_cp + j], IP[o_cp + j + 1]):
                acc += FP[o_vals + t] * F[IP[o_rows + t], 0]
            b[j, 0] = acc
        return
    for j in range(j0, j1):
        for u in range(ns):
            b[j, u] = 0.0
        for t in range(IP[o_cp + j], IP[o_cp + j + 1]):
            v, r = FP[o_vals + t], IP[o_rows + t]
            for u in range(ns):
                b[j, u] += v * F[r, u]


def _make_finger(NC: int, upto: int = 9):
    """``_finger`` compiled for ``NC`` coordinates (its loops unrolled); 0: any.

    ``upto`` < 9 compiles only the first stages (features 1, columns 2, elastic and
    ``tau`` 3, limits and stop codes 4, condition number 5, the rest), for the per-stage
    profile of ``benchmarks/bench_fused.py``: its results are not estimates."""

    @nb.njit(**_JIT)
    def _finger(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr):
        """Finger ``fi`` (its header row ``H[fi]``) at samples ``s0 <= s < s1`` (at most
        :data:`SUB`; ``scr`` the scratch of :func:`_block`, one column per sample); returns
        the number of flagged samples."""
        (forces, raw, clipped, tau, resid, at, cond_o, ill_o, ool_o, valid_o,
         flag_o, A_out, react_o, range_o, det_o) = out  # fmt: skip
        F, ci, si, b, A, x, wb, fb, sf, si_, ws = scr
        n = NC if NC else H[fi, H_N]
        m = n  # square maps only (:func:`.fused.unsupported_reason`)
        nI, L = H[fi, H_NI], H[fi, H_L]
        ncol, nj = H[fi, H_NCOL], H[fi, H_NJ]
        ekind, upper, qo, mo = H[fi, H_EKIND], H[fi, H_UPPER] != 0, H[fi, H_QOFF], H[fi, H_MOFF]
        ks, max_cond = HF[fi, HF_KS], HF[fi, HF_MAXCOND]
        clip_tol, max_angle = HF[fi, HF_CLIP], HF[fi, HF_MAXANG]
        o_inc, o_steps, o_cp, o_rows = H[fi, H_INC], H[fi, H_STEPS], H[fi, H_COLPTR], H[fi, H_ROWS]
        o_vals, o_e = H[fi, H_VALS], H[fi, H_E]
        o_st, o_c0, o_lo, o_hi = H[fi, H_ST], H[fi, H_C0], H[fi, H_LO], H[fi, H_HI]
        o_ql = H[fi, H_QLO]  # lower + tol, upper - tol, lower - tol, upper + tol
        o_a = H[fi, H_AOFF]
        nm = n * m
        flagged = 0
        ns = s1 - s0
        tt, qb, tb = wb[0], wb[1 : 1 + n], wb[1 + n : 1 + 2 * n]
        _transpose(q, s0, s1, qo, n, qb)
        _features(qb, ns, n, nI, L, o_inc, o_steps, IP, FP, F, ci, si)
        if upto < 2:
            return 0
        # the map's and gravity's columns (not the frames'), then the map's entries (its
        # product form), in place of the first nm columns
        _columns(0, 4 * nm, o_cp, o_rows, o_vals, IP, FP, F, b, ns)
        _columns(4 * nm + 6 * m, ncol, o_cp, o_rows, o_vals, IP, FP, F, b, ns)
        for j in range(nm):
            for u in range(ns):
                b[j, u] = b[j, u] * b[2 * nm + j, u] + b[nm + j, u] * b[3 * nm + j, u]
        col = 4 * nm + 6 * m
        if gmode == 3:  # S^T g per sample, in place of the column of g's first component
            for i in range(n):
                x_, y_, z_ = col + i, col + n + i, col + 2 * n + i
                for u in range(ns):
                    s = s0 + u
                    b[x_, u] = g[s, 0] * b[x_, u] + g[s, 1] * b[y_, u]
                    b[x_, u] += g[s, 2] * b[z_, u]
        if upto < 3:
            return 0
        # elastic field and tau = r f - E - G [N m]; squared norm of tau (overflow check)
        huge, ok, on_stop, far = fb[0], fb[1], fb[2], fb[3]
        for u in range(ns):
            tt[u] = 0.0
            huge[u] = False
        for i in range(n):
            # e0 cos(beta) + P, e1 beta, e2 4 k R^2, e3 the increment that is this
            # coordinate (its cosine and sine are the features') or -1, e4, e5 the
            # cosine and sine of beta, e6 r (ligament); e0 k, e1 q0 (linear spring)
            e0, e1, e2 = FP[o_e + i], FP[o_e + n + i], FP[o_e + 2 * n + i]
            ki = int(FP[o_e + 3 * n + i])
            cb, sb, ri = FP[o_e + 4 * n + i], FP[o_e + 5 * n + i], FP[o_e + 6 * n + i]
            gi = col + i if gmode != 0 else 0  # the row of S^T g
            # E into tb[i], one loop per kind (each vectorises), then tau in its place
            if ekind == ELASTIC_LIGAMENT and ki >= 0:  # cos, sin(beta + h) by addition
                for u in range(ns):
                    cbh = cb * ci[ki, u] - sb * si[ki, u]
                    sbh = sb * ci[ki, u] + cb * si[ki, u]
                    tb[i, u] = (e0 - cbh) * sbh * _tanh(qb[i, u] * ks) * e2
            elif ekind == ELASTIC_LIGAMENT:
                for u in range(ns):
                    cbh, sbh = _sincos(qb[i, u] + e1)
                    tb[i, u] = (e0 - cbh) * sbh * _tanh(qb[i, u] * ks) * e2
            elif ekind == ELASTIC_LINEAR:
                for u in range(ns):
                    tb[i, u] = e0 * (qb[i, u] - e1)
            elif ekind == ELASTIC_GIVEN:
                for u in range(ns):
                    tb[i, u] = E_in[s0 + u, qo + i]
            else:
                for u in range(ns):
                    tb[i, u] = 0.0
            for u in range(ns):
                huge[u] = huge[u] | (abs(qb[i, u]) > max_angle)
                t = ri * f[s0 + u] - tb[i, u] - (b[gi, u] if gmode != 0 else 0.0)
                tb[i, u] = t
                tt[u] += t * t
            for u in range(ns):
                tau[s0 + u, qo + i] = tb[i, u]
        if upto < 4:
            return 0
        # joint limits (URDF, through the coupling) and stops (coordinate limits +- tol)
        for u in range(ns):
            ok[u] = True
        for jj in range(nj):
            lo, hi, c0 = FP[o_lo + jj], FP[o_hi + jj], FP[o_c0 + jj]
            for u in range(ns):
                s = s0 + u
                ang = 0.0
                for i in range(n):
                    ang += qb[i, u] * FP[o_st + i * nj + jj]
                ang += c0
                ok[u] = ok[u] & (ang >= lo) & (ang <= hi)
        for u in range(ns):
            on_stop[u] = False
            far[u] = False
        for i in range(n):
            # lower + tol, upper - tol, lower - tol, upper + tol
            a_lo, a_hi = FP[o_ql + i], FP[o_ql + n + i]
            f_lo, f_hi = FP[o_ql + 2 * n + i], FP[o_ql + 3 * n + i]
            for u in range(ns):
                s = s0 + u
                hq = qb[i, u]
                code = 0
                if hq >= a_hi:
                    code = 1
                if hq <= a_lo:
                    code = -1
                at[s, qo + i] = code
                on_stop[u] = on_stop[u] | (code != 0)
                far[u] = far[u] | (hq < f_lo) | (hq > f_hi)
        if upto < 5:
            return 0
        for s in range(s0, s1):
            u = s - s0
            for j in range(nm):
                A[j] = b[j, u]
            # condition number and triangular substitution
            cond = _condition(A, n, upper)
            if upto < 6:
                cond_o[s, fi] = cond
                continue
            if upper:
                for i in range(n - 1, -1, -1):
                    acc = 0.0
                    for j in range(i + 1, n):
                        acc += A[i * m + j] * x[j]
                    x[i] = (tau[s, qo + i] - acc) / A[i * m + i]
            else:
                for i in range(n):
                    acc = 0.0
                    for j in range(i):
                        acc += A[i * m + j] * x[j]
                    x[i] = (tau[s, qo + i] - acc) / A[i * m + i]
            bad = False
            for i in range(n):
                if A[i * m + i] == 0 or not math.isfinite(x[i]):
                    bad = True
            finite = True
            for k in range(m):
                xk = x[k]
                raw[s, mo + k] = xk
                fk = _nonneg(xk)
                forces[s, mo + k] = fk
                if not math.isfinite(fk):
                    finite = False
                clipped[s, mo + k] = xk < -clip_tol
            # residual A forces - tau and its scaled norm (:func:`handmodel._linalg.norms`)
            rmax = 0.0
            rfinite = True
            for i in range(n):
                acc = 0.0
                for k in range(m):
                    acc += A[i * m + k] * forces[s, mo + k]
                r = acc - tau[s, qo + i]
                resid[s, qo + i] = r
                if not math.isfinite(r):
                    rfinite = False
                elif abs(r) > rmax:
                    rmax = abs(r)
            if rfinite and rmax > NORM_SAFE:  # below it, rmax sqrt(acc) (acc <= n) is finite
                acc = 0.0
                for i in range(n):
                    v = resid[s, qo + i] / rmax
                    acc += v * v
                rfinite = math.isfinite(rmax * math.sqrt(acc))
            if o_a >= 0:
                for j in range(nm):
                    A_out[s, o_a + j] = A[j]
            cond_o[s, fi] = cond
            ill = cond > max_cond
            ill_o[s, fi] = ill
            ool_o[s, fi] = not ok[u]
            valid_o[s, fi] = (not ill) & ok[u] & finite
            sound = math.isfinite(tt[u]) & rfinite
            fl = 0
            if on_stop[u] and not far[u] and not bad and sound and not huge[u]:
                fl = REDO
                if n <= 3 and cond <= STOP_MAXCOND:
                    so = stop_sample(A, n, tau[s, qo : qo + n], at[s, qo : qo + n],
                                     x, react_o[s, qo : qo + n], resid[s, qo : qo + n],
                                     range_o[s, mo : mo + m, 0], range_o[s, mo : mo + m, 1],
                                     det_o[s, mo : mo + m], sf, si_, ws[fi])  # fmt: skip
                    if so == SOLVED:
                        fl = STOP
                        alldet = True
                        for k in range(m):
                            raw[s, mo + k] = forces[s, mo + k] = x[k]
                            clipped[s, mo + k] = x[k] < -clip_tol
                            alldet = alldet and det_o[s, mo + k] and math.isfinite(x[k])
                        valid_o[s, fi] = not ill and ok[u] and alldet
            elif bad or on_stop[u] or not sound or huge[u]:
                fl |= REDO
            if far[u]:
                fl |= FAR
            flag_o[s, fi] = fl
            if fl:
                flagged += 1
        return flagged

    return _finger


_FINGER_ANY, _FINGER_1, _FINGER_2, _FINGER_3 = (_make_finger(k) for k in range(4))


@nb.njit(**_JIT)
def _finger(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr):
    """Finger ``fi`` (its header row ``H[fi]``) at samples ``s0 <= s < s1``, by the
    version compiled for its size; returns the number of flagged samples."""
    n = H[fi, H_N]
    if n == 3:
        return _FINGER_3(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)
    if n == 2:
        return _FINGER_2(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)
    if n == 1:
        return _FINGER_1(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)
    return _FINGER_ANY(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)


@nb.njit(**_JIT)
def stage_scratch(sizes, w, ws):
    """The scratch of the stages for blocks of ``w`` samples, of the lengths ``sizes``,
    with ``ws`` (F, :data:`WARM_W`) the fingers' warm-start rows of the stop solver."""
    F = np.empty((sizes[0], w))
    ci = np.empty((sizes[1], w))
    si = np.empty((sizes[1], w))
    b = np.empty((sizes[2], w))
    A = np.empty(sizes[3])
    x = np.empty(sizes[4])
    wb = np.empty((1 + 2 * sizes[4], w))
    fb = np.empty((4, w), np.bool_)
    sf = np.empty(STOP_F)  # the stop solver's scratch
    si_ = np.empty(STOP_I, np.int64)
    return (F, ci, si, b, A, x, wb, fb, sf, si_, ws)


@nb.njit(**_JIT)
def _block(s0, s1, q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out, ws):
    """Every finger at samples ``s0 <= s < s1``, with scratch buffers of the lengths
    ``sizes`` and ``ws`` (F, :data:`WARM_W`) the fingers' warm-start rows of the stop
    solver (carried from sample to sample); returns the count of flagged (sample,
    finger) pairs."""
    w = max(1, min(SUB, s1 - s0))  # scratch columns: one stage block, or fewer samples
    scr = stage_scratch(sizes, w, ws)
    count = 0
    for a in range(s0, s1, w):
        e = min(s1, a + w)
        for fi in range(H.shape[0]):
            count += _finger(a, e, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, scr)
    return count


# every kernel is its own Python function: numba's disk cache keys a function's
# compiled versions by its name and signature, not by options such as ``parallel``
@nb.njit(parallel=True, **_JIT)
def paper_batch(q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out, warm):
    """Every finger of every sample, blocks of samples on numba's threads; returns the
    count of flagged (sample, finger) pairs (:data:`REDO` or :data:`FAR`). ``warm``:
    the stop solver starts each sample from the bases of the previous one in its block
    (False: it enumerates every basis; the results are the same to round-off)."""
    N = q.shape[0]
    flagged = 0
    for blk in nb.prange((N + BLOCK - 1) // BLOCK):
        s0, s1 = blk * BLOCK, min(N, (blk + 1) * BLOCK)
        ws = np.zeros((H.shape[0], WARM_W), np.int64)
        if not warm:
            ws[:, 0] = -1
        flagged += _block(s0, s1, q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out, ws)
    return flagged


def _frames(q, H, IP, FP, sizes, points, dirs):
    """Contact points [m] and directions of every finger (the columns :func:`_finger`
    leaves out), written into ``points`` and ``dirs`` (N, sum m, 3)."""
    N = q.shape[0]
    for blk in nb.prange((N + SUB - 1) // SUB):
        F = np.empty((sizes[0], SUB))
        ci = np.empty((sizes[1], SUB))
        si = np.empty((sizes[1], SUB))
        b = np.empty((sizes[2], SUB))
        qb = np.empty((sizes[4], SUB))
        s0, s1 = blk * SUB, min(N, (blk + 1) * SUB)
        for fi in range(H.shape[0]):
            n, m, nI, L = H[fi, H_N], H[fi, H_M], H[fi, H_NI], H[fi, H_L]
            qo, mo, o_inc, o_steps = H[fi, H_QOFF], H[fi, H_MOFF], H[fi, H_INC], H[fi, H_STEPS]
            o_cp, o_rows, o_vals = H[fi, H_COLPTR], H[fi, H_ROWS], H[fi, H_VALS]
            col = 4 * n * m
            _transpose(q, s0, s1, qo, n, qb)
            _features(qb, s1 - s0, n, nI, L, o_inc, o_steps, IP, FP, F, ci, si)
            _columns(col, col + 6 * m, o_cp, o_rows, o_vals, IP, FP, F, b, s1 - s0)
            for s in range(s0, s1):
                for k in range(m):
                    for c in range(3):
                        points[s, mo + k, c] = b[col + 3 * k + c, s - s0]
                        dirs[s, mo + k, c] = b[col + 3 * m + 3 * k + c, s - s0]


frames_batch = nb.njit(parallel=True, **_JIT)(_frames)  # the frames of a batch


@nb.njit(**_JIT)
def paper_step(
    q, f, g, E_in, H, HF, IP, FP, gmode, sizes,
    o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14, ws,
):  # fmt: skip
    """:func:`paper_batch` on the calling thread (a one-sample streaming step: no thread
    start), with the outputs as separate arguments (a call from Python types arrays
    faster than a tuple of them); ``ws`` (F, :data:`WARM_W`) the stop solver's
    warm-start rows, kept by the caller from step to step."""
    out = (o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14)
    count = _block(0, q.shape[0], q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out, ws)
    for s in range(q.shape[0]):  # off the stops: no reaction, determined, range the forces
        for fi in range(H.shape[0]):
            if o10[s, fi] & STOP:
                continue
            qo, mo = H[fi, H_QOFF], H[fi, H_MOFF]
            for i in range(H[fi, H_N]):
                o12[s, qo + i] = 0.0
            for k in range(H[fi, H_M]):
                o13[s, mo + k, 0] = o13[s, mo + k, 1] = o0[s, mo + k]
                o14[s, mo + k] = not (o10[s, fi] & FAR)
    return count
