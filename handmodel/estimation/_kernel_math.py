"""Private: elementary functions of the compiled kernels, written to vectorise (numba).

``math.sin``, ``math.cos`` and ``math.tanh`` are calls into the C library, one sample
at a time. :func:`sincos` and :func:`tanh` are the same functions as straight-line
arithmetic (argument reduction, polynomials, selects instead of branches), so that a
loop over samples calling them compiles to SIMD instructions: several samples per
instruction. Accuracy (``tests/test_kernel_math.py``, against NumPy): ``sin`` and
``cos`` within 2.3e-16 absolute for ``|x| <= 1e3`` [rad] and 2e-15 up to ``1e6``;
``tanh`` within 4 ulp relative. NaN propagates. Used by :mod:`._paper_kernel`.

numba's disk cache of :mod:`._paper_kernel` holds these functions compiled into its
own and is keyed by that file alone: after editing this one, delete the ``*.nbi`` and
``*.nbc`` files of ``_paper_kernel`` in ``__pycache__``.
"""

from __future__ import annotations

import math

import numba as nb

from ._stop_kernel import JIT as _JIT

# fdlibm's kernels of sin and cos on [-pi/4, pi/4] (error below one ulp there)
_S1, _S2, _S3 = (
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
)
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = (
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)
#: 2 / pi, and pi / 2 in three parts of 33 bits (``k * part`` exact for ``|k| < 2^20``).
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_2, _PIO2_3 = (
    1.57079632673412561417e00,
    6.07710050650619224932e-11,
    2.02226624879595063154e-21,
)
#: ln 2 in two parts (``k * hi`` exact for ``|k| < 2^11``).
_LN2_HI, _LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
#: ``1 / d!`` for ``d = 2 .. 13``: expm1's Taylor coefficients.
_E = (
    0.5,
    0.16666666666666666,
    0.041666666666666664,
    0.008333333333333333,
    0.001388888888888889,
    0.0001984126984126984,
    2.48015873015873e-05,
    2.7557319223985893e-06,
    2.755731922398589e-07,
    2.505210838544172e-08,
    2.08767569878681e-09,
    1.6059043836821613e-10,
)


@nb.njit(**_JIT)
def nonneg(x: float) -> float:
    """``np.maximum(x, 0.0)`` (NaN propagates)."""
    return 0.0 if x < 0.0 else x


@nb.njit(**_JIT)
def sincos(x: float) -> tuple[float, float]:
    """``(cos(x), sin(x))`` of an angle [rad]: ``x - k pi/2`` reduced by Cody and Waite's
    three-part ``pi/2``, fdlibm's polynomials, the quadrant by selects."""
    k = math.floor(x * _INV_PIO2 + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    sn = r + z * r * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    cr = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + z * cr)
    # the quadrant k mod 4 in floats (an integer conversion would not vectorise)
    m4 = k - 4.0 * math.floor(k * 0.25)
    odd = (m4 == 1.0) | (m4 == 3.0)
    sv = cs if odd else sn
    cv = sn if odd else cs
    s = -sv if m4 >= 2.0 else sv
    c = -cv if ((m4 == 1.0) | (m4 == 2.0)) else cv
    if not abs(x) <= 1e300:  # infinite or NaN: NaN
        c = s = x - x
    return c, s


@nb.njit(**_JIT)
def _pow2(k: float) -> float:
    """``2.0 ** k`` for a whole ``0 <= k < 64``, exactly, by six selects in floats."""
    p = 1.0
    p, k = (p * 4294967296.0, k - 32.0) if k >= 32.0 else (p, k)
    p, k = (p * 65536.0, k - 16.0) if k >= 16.0 else (p, k)
    p, k = (p * 256.0, k - 8.0) if k >= 8.0 else (p, k)
    p, k = (p * 16.0, k - 4.0) if k >= 4.0 else (p, k)
    p, k = (p * 4.0, k - 2.0) if k >= 2.0 else (p, k)
    p, k = (p * 2.0, k - 1.0) if k >= 1.0 else (p, k)
    return p


@nb.njit(**_JIT)
def tanh(x: float) -> float:
    """``tanh(x)``: ``e / (e + 2)`` with ``e = expm1(2 |x|)`` (a reduction by ``ln 2``
    and its Taylor polynomial to degree 13), the sign of ``x``."""
    a = min(2.0 * abs(x), 40.0)  # tanh(20) is 1 to the last bit; NaN stays NaN
    k = math.floor(a * _INV_LN2 + 0.5)
    r = (a - k * _LN2_HI) - k * _LN2_LO
    # expm1(r) = r + r^2 (1/2! + r (1/3! + ... + r / 13!)), |r| <= ln(2) / 2
    p = _E[11]
    p = p * r + _E[10]
    p = p * r + _E[9]
    p = p * r + _E[8]
    p = p * r + _E[7]
    p = p * r + _E[6]
    p = p * r + _E[5]
    p = p * r + _E[4]
    p = p * r + _E[3]
    p = p * r + _E[2]
    p = p * r + _E[1]
    p = p * r + _E[0]
    em1 = r + r * r * p  # expm1(r)
    t = _pow2(k)
    e = t * em1 + (t - 1.0)  # expm1(a) = 2^k (1 + expm1(r)) - 1
    v = e / (e + 2.0)
    return math.copysign(v, x)
