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
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._stop_kernel import JIT as _JIT
from ._stop_kernel import SOLVED, stop_sample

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

#: Samples per parallel block (scratch buffers are allocated once per block).
BLOCK = 1024


@nb.njit(**_JIT)
def _nonneg(x: float) -> float:
    """``np.maximum(x, 0.0)`` (NaN propagates)."""
    return 0.0 if x < 0.0 else x


@nb.njit(**_JIT)
def _top_of_complement(b00, b11, b22, b01, b02, b12, lam3):
    """:func:`handmodel._linalg._top_of_complement` for one matrix."""
    m00, m11, m22 = b00 - lam3, b11 - lam3, b22 - lam3
    x0, y0, z0 = b01 * b12 - b02 * m11, b02 * b01 - m00 * b12, m00 * m11 - b01 * b01
    x1, y1, z1 = b01 * m22 - b02 * b12, b02 * b02 - m00 * m22, m00 * b12 - b01 * b02
    x2, y2, z2 = m11 * m22 - b12 * b12, b12 * b02 - b01 * m22, b01 * b12 - m11 * b02
    s = math.copysign(1.0, x0 * x1 + y0 * y1 + z0 * z1)
    x0, y0, z0 = x0 + s * x1, y0 + s * y1, z0 + s * z1
    s = math.copysign(1.0, x0 * x2 + y0 * y2 + z0 * z2)
    x0, y0, z0 = x0 + s * x2, y0 + s * y2, z0 + s * z2
    inv = 1.0 / math.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
    ex, ey, ez = x0 * inv, y0 * inv, z0 * inv
    sg = math.copysign(1.0, ez)
    a = -1.0 / (sg + ez)
    b = ex * ey * a
    ux, uy, uz = 1.0 + sg * ex * ex * a, sg * b, -sg * ex
    wx, wy, wz = b, sg + ey * ey * a, -ey
    bux = b00 * ux + b01 * uy + b02 * uz
    buy = b01 * ux + b11 * uy + b12 * uz
    buz = b02 * ux + b12 * uy + b22 * uz
    bwx = b00 * wx + b01 * wy + b02 * wz
    bwy = b01 * wx + b11 * wy + b12 * wz
    bwz = b02 * wx + b12 * wy + b22 * wz
    a = ux * bux + uy * buy + uz * buz
    b = ux * bwx + uy * bwy + uz * bwz
    c = wx * bwx + wy * bwy + wz * bwz
    h = 0.5 * (a - c)
    return 0.5 * (a + c) + math.sqrt(h * h + b * b)


@nb.njit(**_JIT)
def _cos_third(r):
    """``cos(acos(r) / 3)`` for ``0 <= r <= 1``: the largest root of ``4 c^3 - 3 c = r``.

    A quartic fit (error below 1e-5) refined by two Newton steps, where the root is
    simple (the derivative ``12 c^2 - 3 >= 6``): within an ulp of the trigonometric
    value, without its two calls.
    """
    c = 0.86603448 + r * (0.16637583 + r * (-0.045855903 + r * (0.017503085 - r * 0.0040643254)))
    for _ in range(2):
        c -= (c * (4.0 * c * c - 3.0) - r) / (12.0 * c * c - 3.0)
    return c


@nb.njit(**_JIT)
def _lambda_max_sym3(b00, b11, b22, b01, b02, b12):
    """:func:`handmodel._linalg._lambda_max_sym3` for one matrix (the cosine of a third
    of the angle by :func:`_cos_third`)."""
    q = (b00 + b11 + b22) / 3.0
    d0, d1, d2 = b00 - q, b11 - q, b22 - q
    off = b01 * b01 + b02 * b02 + b12 * b12
    p = math.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0)
    if p > 0:
        det = (
            d0 * (d1 * d2 - b12 * b12)
            - b01 * (b01 * d2 - b12 * b02)
            + b02 * (b01 * b12 - d1 * b02)
        )
        r = det / (2.0 * p * p * p)
        if r < -1.0:
            r = -1.0
        elif r > 1.0:
            r = 1.0
    else:
        r = 1.0
    if r >= 0:
        return q + 2.0 * p * _cos_third(r)
    # the smallest eigenvalue is the isolated one: cos(acos(r) / 3 + 2 pi / 3) is the
    # smallest root of 4 c^3 - 3 c = r, the opposite of the largest for -r
    lam3 = q - 2.0 * p * _cos_third(-r)
    top = _top_of_complement(b00, b11, b22, b01, b02, b12, lam3)
    if math.isfinite(top):
        return top
    return q + 2.0 * p * math.cos(math.acos(r) / 3.0)


@nb.njit(**_JIT)
def _gram_top(a0, a1, a2, a3, a4, a5, a6, a7, a8):
    """Largest eigenvalue of ``M^T M``, M given by its 9 entries ``a[3 i + j]``."""
    return _lambda_max_sym3(
        a0 * a0 + a3 * a3 + a6 * a6,
        a1 * a1 + a4 * a4 + a7 * a7,
        a2 * a2 + a5 * a5 + a8 * a8,
        a0 * a1 + a3 * a4 + a6 * a7,
        a0 * a2 + a3 * a5 + a6 * a8,
        a1 * a2 + a4 * a5 + a7 * a8,
    )


@nb.njit(**_JIT)
def _condition3(A, upper):
    """:func:`handmodel._linalg._condition3` for one exactly triangular matrix (9 entries)."""
    scale = 0.0
    for i in range(9):
        v = abs(A[i])
        if v > scale:
            scale = v
    d = 1.0 / scale if scale > 0 else 1.0  # one division, not nine (an ulp apart)
    a0, a1, a2 = A[0] * d, A[1] * d, A[2] * d
    a3, a4, a5 = A[3] * d, A[4] * d, A[5] * d
    a6, a7, a8 = A[6] * d, A[7] * d, A[8] * d
    singular = A[0] == 0 or A[4] == 0 or A[8] == 0
    if upper:  # the inverse of U, written out
        u00, u01, u02, u11, u12, u22 = a0, a1, a2, a4, a5, a8
    else:  # inv(L) = inv(L^T)^T
        u00, u01, u02, u11, u12, u22 = a0, a3, a6, a4, a7, a8
    i00, i11, i22 = 1.0 / u00, 1.0 / u11, 1.0 / u22
    i12 = -u12 * i22 * i11
    i01 = -u01 * i11 * i00
    i02 = -(u01 * i12 + u02 * i22) * i00
    la = _gram_top(a0, a1, a2, a3, a4, a5, a6, a7, a8)
    if upper:
        li = _gram_top(i00, i01, i02, 0.0, i11, i12, 0.0, 0.0, i22)
    else:
        li = _gram_top(i00, 0.0, 0.0, i01, i11, 0.0, i02, i12, i22)
    cond = math.sqrt(_nonneg(la) * _nonneg(li))
    if singular or not math.isfinite(cond):
        return np.inf
    return cond if cond > 1.0 else 1.0


@nb.njit(**_JIT)
def _condition2(A):
    """:func:`handmodel._linalg._condition2` for one matrix (4 entries)."""
    scale = max(max(abs(A[0]), abs(A[1])), max(abs(A[2]), abs(A[3])))
    if not scale > 0:
        scale = 1.0
    a, b, c, d = A[0] / scale, A[1] / scale, A[2] / scale, A[3] / scale
    s1 = 0.5 * (math.sqrt((a + d) ** 2 + (c - b) ** 2) + math.sqrt((a - d) ** 2 + (b + c) ** 2))
    det = a * d - b * c
    if det == 0:
        return np.inf
    cond = s1 * s1 / abs(det)
    return cond if cond > 1.0 else 1.0


@nb.njit(**_JIT)
def _condition(A, n, upper):
    """Closed-form 2-norm condition number (n <= 3); NaN: to be computed afterwards."""
    if n == 1:
        return 1.0 if A[0] != 0 else np.inf
    if n == 2:
        return _condition2(A)
    if n == 3:
        return _condition3(A, upper)
    return np.nan


@nb.njit(**_JIT)
def _features(q, s, qo, n, nI, L, o_inc, o_steps, IP, FP, F, ci, si):
    """Features ``[1, cos(phi), sin(phi)]`` of sample ``s`` by angle addition over the
    increments (:meth:`PlanarChain.features`); ``ci``, ``si`` the increments'."""
    F[0] = 1.0
    for k in range(nI):
        acc = 0.0
        for j in range(n):
            acc += FP[o_inc + k * n + j] * q[s, qo + j]
        ci[k] = math.cos(acc)
        si[k] = math.sin(acc)
    for st in range(L):
        lvl, p, k = IP[o_steps + 3 * st], IP[o_steps + 3 * st + 1], IP[o_steps + 3 * st + 2]
        if p == 0:
            F[lvl] = ci[k]
            F[L + lvl] = si[k]
        else:
            cp, sp = F[p], F[L + p]
            F[lvl] = cp * ci[k] - sp * si[k]
            F[L + lvl] = sp * ci[k] + cp * si[k]


@nb.njit(**_JIT)
def _columns(j0, j1, o_cp, o_rows, o_vals, IP, FP, F, b):
    """Output columns ``j0 <= j < j1``: sparse dot products of coefficients and features."""
    for j in range(j0, j1):
        acc = 0.0
        for t in range(IP[o_cp + j], IP[o_cp + j + 1]):
            acc += FP[o_vals + t] * F[IP[o_rows + t]]
        b[j] = acc


def _make_finger(NC: int):
    """``_finger`` compiled for ``NC`` coordinates (its loops unrolled); 0: any."""

    @nb.njit(**_JIT)
    def _finger(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G):
        """Finger ``fi`` (its header row ``H[fi]``) at samples ``s0 <= s < s1``; returns the
        number of flagged samples."""
        (forces, raw, clipped, tau, resid, at, cond_o, ill_o, ool_o, valid_o,
         flag_o, A_out, react_o, range_o, det_o) = out  # fmt: skip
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
        for s in range(s0, s1):
            _features(q, s, qo, n, nI, L, o_inc, o_steps, IP, FP, F, ci, si)
            # the map's and gravity's columns (not the frames'): sparse dot products
            _columns(0, 4 * nm, o_cp, o_rows, o_vals, IP, FP, F, b)
            _columns(4 * nm + 6 * m, ncol, o_cp, o_rows, o_vals, IP, FP, F, b)
            for j in range(nm):
                A[j] = b[j] * b[2 * nm + j] + b[nm + j] * b[3 * nm + j]
            col = 4 * nm + 6 * m
            for i in range(n):
                if gmode == 1:
                    G[i] = b[col + i]
                elif gmode == 3:
                    G[i] = g[s, 0] * b[col + i] + g[s, 1] * b[col + n + i]
                    G[i] += g[s, 2] * b[col + 2 * n + i]
                else:
                    G[i] = 0.0
            # elastic field and tau = r f - E - G; squared norm of tau (overflow check)
            tt = 0.0
            huge = False
            for i in range(n):
                hq = q[s, qo + i]
                if abs(hq) > max_angle:
                    huge = True
                E = 0.0
                if ekind == ELASTIC_LIGAMENT:
                    # e0 cos(beta) + P, e1 beta, e2 4 k R^2, e3 the increment that is this
                    # coordinate (its cosine and sine are the features') or -1, e4, e5 the
                    # cosine and sine of beta
                    ki = int(FP[o_e + 3 * n + i])
                    if ki >= 0:  # cos, sin(beta + h) by angle addition
                        cb, sb = FP[o_e + 4 * n + i], FP[o_e + 5 * n + i]
                        cbh = cb * ci[ki] - sb * si[ki]
                        sbh = sb * ci[ki] + cb * si[ki]
                    else:
                        bh = hq + FP[o_e + n + i]
                        cbh, sbh = math.cos(bh), math.sin(bh)
                    E = (FP[o_e + i] - cbh) * sbh * math.tanh(hq * ks) * FP[o_e + 2 * n + i]
                elif ekind == ELASTIC_LINEAR:  # e0 k, e1 q0
                    E = FP[o_e + i] * (hq - FP[o_e + n + i])
                elif ekind == ELASTIC_GIVEN:
                    E = E_in[s, qo + i]
                t = FP[o_e + 6 * n + i] * f[s] - E - G[i]
                tau[s, qo + i] = t
                tt += t * t
            # joint limits (URDF, through the coupling) and stops (coordinate limits +- tol)
            ok = True
            for jj in range(nj):
                ang = 0.0
                for i in range(n):
                    ang += q[s, qo + i] * FP[o_st + i * nj + jj]
                ang += FP[o_c0 + jj]
                if not (ang >= FP[o_lo + jj] and ang <= FP[o_hi + jj]):
                    ok = False
            on_stop = False
            far = False
            for i in range(n):
                hq = q[s, qo + i]
                code = 0
                if hq >= FP[o_ql + n + i]:
                    code = 1
                if hq <= FP[o_ql + i]:
                    code = -1
                at[s, qo + i] = code
                if code != 0:
                    on_stop = True
                if hq < FP[o_ql + 2 * n + i] or hq > FP[o_ql + 3 * n + i]:
                    far = True
            # condition number and triangular substitution
            cond = _condition(A, n, upper)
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
            if rfinite and rmax > 0:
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
            ool_o[s, fi] = not ok
            valid_o[s, fi] = not ill and ok and finite
            sound = math.isfinite(tt) and rfinite
            fl = 0
            if on_stop and not far and not bad and sound and not huge:
                fl = REDO
                if n <= 3 and cond <= STOP_MAXCOND:
                    so = stop_sample(A, n, tau[s, qo : qo + n], at[s, qo : qo + n],
                                     x, react_o[s, qo : qo + n], resid[s, qo : qo + n],
                                     range_o[s, mo : mo + m, 0], range_o[s, mo : mo + m, 1],
                                     det_o[s, mo : mo + m])  # fmt: skip
                    if so == SOLVED:
                        fl = STOP
                        alldet = True
                        for k in range(m):
                            raw[s, mo + k] = forces[s, mo + k] = x[k]
                            clipped[s, mo + k] = x[k] < -clip_tol
                            alldet = alldet and det_o[s, mo + k] and math.isfinite(x[k])
                        valid_o[s, fi] = not ill and ok and alldet
            elif bad or on_stop or not sound or huge:
                fl |= REDO
            if far:
                fl |= FAR
            flag_o[s, fi] = fl
            if fl:
                flagged += 1
        return flagged

    return _finger


_FINGER_ANY, _FINGER_1, _FINGER_2, _FINGER_3 = (_make_finger(k) for k in range(4))


@nb.njit(**_JIT)
def _finger(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G):
    """Finger ``fi`` (its header row ``H[fi]``) at samples ``s0 <= s < s1``, by the
    version compiled for its size; returns the number of flagged samples."""
    n = H[fi, H_N]
    if n == 3:
        return _FINGER_3(
            s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G
        )
    if n == 2:
        return _FINGER_2(
            s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G
        )
    if n == 1:
        return _FINGER_1(
            s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G
        )
    return _FINGER_ANY(s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G)


@nb.njit(**_JIT)
def _block(s0, s1, q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out):
    """Every finger at samples ``s0 <= s < s1``, with scratch buffers of the lengths
    ``sizes``; returns the count of flagged (sample, finger) pairs."""
    F = np.empty(sizes[0])
    ci = np.empty(sizes[1])
    si = np.empty(sizes[1])
    b = np.empty(sizes[2])
    A = np.empty(sizes[3])
    x = np.empty(sizes[4])
    G = np.empty(sizes[4])
    count = 0
    for fi in range(H.shape[0]):
        count += _finger(
            s0, s1, fi, H, HF, IP, FP, q, f, g, E_in, gmode, out, F, ci, si, b, A, x, G
        )
    return count


# every kernel is its own Python function: numba's disk cache keys a function's
# compiled versions by its name and signature, not by options such as ``parallel``
@nb.njit(parallel=True, **_JIT)
def paper_batch(q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out):
    """Every finger of every sample, blocks of samples on numba's threads; returns the
    count of flagged (sample, finger) pairs (:data:`REDO` or :data:`FAR`)."""
    N = q.shape[0]
    flagged = 0
    for blk in nb.prange((N + BLOCK - 1) // BLOCK):
        s0, s1 = blk * BLOCK, min(N, (blk + 1) * BLOCK)
        flagged += _block(s0, s1, q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out)
    return flagged


def _frames(q, H, IP, FP, sizes, points, dirs):
    """Contact points [m] and directions of every finger (the columns :func:`_finger`
    leaves out), written into ``points`` and ``dirs`` (N, sum m, 3)."""
    N = q.shape[0]
    for blk in nb.prange((N + BLOCK - 1) // BLOCK):
        F = np.empty(sizes[0])
        ci = np.empty(sizes[1])
        si = np.empty(sizes[1])
        b = np.empty(sizes[2])
        for fi in range(H.shape[0]):
            n, m, nI, L = H[fi, H_N], H[fi, H_M], H[fi, H_NI], H[fi, H_L]
            qo, mo, o_inc, o_steps = H[fi, H_QOFF], H[fi, H_MOFF], H[fi, H_INC], H[fi, H_STEPS]
            o_cp, o_rows, o_vals = H[fi, H_COLPTR], H[fi, H_ROWS], H[fi, H_VALS]
            col = 4 * n * m
            for s in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
                _features(q, s, qo, n, nI, L, o_inc, o_steps, IP, FP, F, ci, si)
                _columns(col, col + 6 * m, o_cp, o_rows, o_vals, IP, FP, F, b)
                for k in range(m):
                    for c in range(3):
                        points[s, mo + k, c] = b[col + 3 * k + c]
                        dirs[s, mo + k, c] = b[col + 3 * m + 3 * k + c]


frames_batch = nb.njit(parallel=True, **_JIT)(_frames)  # the frames of a batch


@nb.njit(**_JIT)
def paper_step(
    q, f, g, E_in, H, HF, IP, FP, gmode, sizes,
    o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14,
):  # fmt: skip
    """:func:`paper_batch` on the calling thread (a one-sample streaming step: no thread
    start), with the outputs as separate arguments (a call from Python types arrays
    faster than a tuple of them)."""
    out = (o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o12, o13, o14)
    count = _block(0, q.shape[0], q, f, g, E_in, H, HF, IP, FP, gmode, sizes, out)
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
