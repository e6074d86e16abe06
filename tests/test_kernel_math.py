"""The vectorisable sine, cosine and tanh of the compiled kernels against NumPy's."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

import numba as nb

from handmodel.estimation import _kernel_math as km


@nb.njit(cache=False)
def _sincos_all(x):
    c, s = np.empty_like(x), np.empty_like(x)
    for u in range(len(x)):
        c[u], s[u] = km.sincos(x[u])
    return c, s


@nb.njit(cache=False)
def _tanh_all(x):
    out = np.empty_like(x)
    for u in range(len(x)):
        out[u] = km.tanh(x[u])
    return out


def _angles(rng, bound: float, count: int) -> np.ndarray:
    """Random angles, the multiples of pi/4 (quadrant edges) and their neighbours."""
    k = np.arange(
        -np.floor(min(bound, 1e3) / (np.pi / 4)), np.floor(min(bound, 1e3) / (np.pi / 4))
    )
    edges = k * (np.pi / 4)
    edges = np.concatenate([edges, np.nextafter(edges, np.inf), np.nextafter(edges, -np.inf)])
    return np.concatenate([rng.uniform(-bound, bound, count), edges, [0.0, -0.0, 5e-324]])


@pytest.mark.parametrize(("bound", "tol"), [(4.0, 2.3e-16), (1e3, 2.3e-16), (1e6, 2e-15)])
def test_sincos_equals_numpy(rng, bound, tol):
    x = _angles(rng, bound, 200_000)
    c, s = _sincos_all(x)
    assert np.max(np.abs(c - np.cos(x))) <= tol
    assert np.max(np.abs(s - np.sin(x))) <= tol
    # an identity the reference does not enter: the Pythagorean one
    assert np.max(np.abs(c * c + s * s - 1.0)) <= 4.5e-16


def test_sincos_of_non_finite_angles_is_nan():
    c, s = _sincos_all(np.array([np.nan, np.inf, -np.inf]))
    assert np.all(np.isnan(c)) and np.all(np.isnan(s))


def test_tanh_equals_numpy_to_a_few_ulp(rng):
    x = np.concatenate(
        [
            rng.uniform(-1.0, 1.0, 100_000),
            rng.uniform(-25.0, 25.0, 100_000),
            np.logspace(-300, 1.5, 2000),
            -np.logspace(-300, 1.5, 2000),
            np.arange(-60, 61) * (np.log(2) / 2),  # edges of the ln 2 reduction
            [0.0, 19.9, 20.0, 20.1, 40.0, 1e300, -1e300, np.inf, -np.inf],
        ]
    )
    got, ref = _tanh_all(x), np.tanh(x)
    assert np.all(np.abs(got - ref) <= 4 * np.spacing(np.abs(ref)))
    assert np.all(np.abs(got) <= 1.0)
    assert np.all(np.signbit(got[x != 0]) == np.signbit(x[x != 0]))
    assert np.isnan(_tanh_all(np.array([np.nan]))[0])


def test_pow2_is_exact():
    for k in range(64):
        assert km._pow2(float(k)) == 2.0**k
