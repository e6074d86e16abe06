"""Private: closed-form 2-norm condition numbers of small maps, compiled (numba).

One matrix at a time, the operations of :func:`handmodel._linalg._condition2` and
:func:`handmodel._linalg._condition3` (the largest eigenvalues of ``A^T A`` and of its
inverse's Gram matrix in closed form) in the same order, so that both agree to
round-off; :func:`_cos_third` replaces ``cos(acos(r) / 3)`` by a polynomial refined by
Newton steps, within an ulp. Used by :mod:`._paper_kernel`.

numba's disk cache of :mod:`._paper_kernel` holds these functions compiled into its
own and is keyed by that file alone: after editing this one, delete the ``*.nbi`` and
``*.nbc`` files of ``_paper_kernel`` in ``__pycache__``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._kernel_math import nonneg as _nonneg
from ._stop_kernel import JIT as _JIT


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
def condition(A, n, upper):
    """Closed-form 2-norm condition number (n <= 3); NaN: to be computed afterwards."""
    if n == 1:
        return 1.0 if A[0] != 0 else np.inf
    if n == 2:
        return _condition2(A)
    if n == 3:
        return _condition3(A, upper)
    return np.nan
