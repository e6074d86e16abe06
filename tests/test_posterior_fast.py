"""The fast paths of the compiled ``"auto"`` posterior against independent references.

* the compiled point estimates (median, geometric median, relative) equal
  :func:`handmodel.estimation._point.point_estimate` on the same draws;
* the geometric median minimises the sum of distances (checked against perturbations);
* the closed-form inverse and log determinant of the precisions against NumPy's.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from handmodel.estimation._point import point_estimate


def _kernel_point(code, n, t):
    """The compiled point estimate of draws ``n``, ``t`` (S, m) of one sample."""
    from handmodel.estimation._point_kernel import point_into

    nm, tm = np.ascontiguousarray(n.T), np.ascontiguousarray(t.T)
    m, S = nm.shape
    srt = np.sort(nm, axis=1)
    forces, tangential = np.zeros(m), np.zeros(m)
    point_into(code, nm, tm, srt, np.zeros(S), forces, tangential, np.zeros(2 * m), np.zeros(S))
    return forces, tangential


def _draws(rng, S, m):
    """Draws as the posterior's: many exact zeros (phalanges not touching), the rest
    positive, the tangential a signed fraction of the normal."""
    n = np.abs(rng.normal(1.0, 0.7, (S, m))) * (rng.random((S, m)) < 0.7)
    return n, n * rng.uniform(-0.8, 0.8, (S, m))


@pytest.mark.parametrize("S", [200, 201, 37])
def test_compiled_point_estimates_equal_the_numpy_ones_on_the_same_draws(rng, S):
    from handmodel.estimation._point_kernel import CODES

    for _ in range(20):
        n, t = _draws(rng, S, 3)
        for scale in (1.0, 0.01):  # 0.01: every draw below the relative's floor
            ns, ts = n * scale, t * scale
            for point in ("median", "geomedian", "relative"):
                ref_n, ref_t = point_estimate(ns[None], ts[None], point)
                got_n, got_t = _kernel_point(CODES[point], ns, ts)
                np.testing.assert_allclose(got_n, ref_n[0], rtol=0, atol=1e-9)
                np.testing.assert_allclose(got_t, ref_t[0], rtol=0, atol=1e-9)


def test_the_compiled_geometric_median_minimises_the_distance_sum(rng):
    """Independent of the NumPy path: no nearby point has a smaller sum of distances
    (to the stopping step's order)."""
    from handmodel.estimation._point_kernel import CODES

    n, t = _draws(rng, 300, 3)
    x = np.concatenate([n, t], axis=1)
    gn, gt = _kernel_point(CODES["geomedian"], n, t)
    y = np.concatenate([gn, gt])

    def cost(p):
        return np.linalg.norm(x - p, axis=1).sum()

    base = cost(y)
    for _ in range(50):
        d = rng.normal(size=6)
        assert cost(y + 1e-2 * d / np.linalg.norm(d)) > base - 1e-6


@pytest.mark.parametrize("scale", [1.0, 1e-150, 1e150])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_the_closed_form_inverse_and_log_determinant_match_numpy(rng, k, scale):
    """The precision's inverse and ``log det`` (one log of a product, or the sum of
    logs where the product leaves the floating-point range) against NumPy's."""
    from handmodel.estimation._posterior_kernel import _spd_inverse

    for _ in range(20):
        X = rng.normal(size=(k + 2, k))
        M = (X.T @ X + 0.1 * np.eye(k)) * scale
        out = np.zeros((3, 3))
        logdet = _spd_inverse(M, k, out)
        sign, ref = np.linalg.slogdet(M)
        assert sign > 0 and abs(logdet - ref) < 1e-10 * max(1.0, abs(ref))
        np.testing.assert_allclose(out[:k, :k] @ M, np.eye(k), atol=1e-9)


@pytest.mark.parametrize("point", ["mean", "median", "geomedian"])
def test_torques_out_of_range_give_finite_forces_as_before(rng, point):
    """No finite weight (the Gaussian evidence overflows): the draws come from the
    hypotheses in order (the first: no contact), so the forces are 0, not NaN, and
    the next sample's are its own."""
    from test_posterior import _synthetic_columns

    from handmodel.estimation.posterior import TorqueNoise
    from handmodel.estimation.posterior_compiled import compiled_posterior
    from handmodel.estimation.prior import bundled_prior

    prior = bundled_prior("softhand")
    cols = _synthetic_columns(rng, 3, 3, 3)
    tau = np.array([[0.01, 0.02, 0.01], [1e300, 1e300, 1e300], [0.01, 0.02, 0.01]])
    post = compiled_posterior(cols, tau, prior, TorqueNoise(prior.noise_std), point=point)
    assert np.all(post.forces[1] == 0) and np.all(post.tangential[1] == 0)
    alone = compiled_posterior(
        cols, tau[:1], prior, TorqueNoise(prior.noise_std), point=point, threads=False
    )
    assert np.all(np.isfinite(post.forces)) and np.any(post.forces[0] > 0)
    np.testing.assert_array_equal(post.forces[0], alone.forces[0])
