"""The point estimates of the "auto" posterior (mean, median, geometric median) against
independent references: a general-purpose minimiser and NumPy's statistics."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _relaxed_cases import torques
from scipy.optimize import minimize
from test_posterior import EVERYWHERE, _columns, _prior

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation._point import point_estimate
from handmodel.estimation.posterior import TorqueNoise, contact_posterior
from handmodel.estimation.prior import ContactPrior
from handmodel.exceptions import ParameterError

P = softhand.DEFAULTS


def test_geometric_median_minimises_the_mean_distance(rng):
    """Skewed, two-mode draws: the geometric median is the minimiser of the summed
    Euclidean distance (Nelder-Mead from another start), not the mean."""
    N, S, m = 4, 200, 3
    mode = rng.random((N, S, 1)) < 0.7
    n = np.where(mode, 1.0, 3.0) + 0.2 * rng.standard_normal((N, S, m))
    t = np.where(mode, -0.5, 0.8) * n + 0.05 * rng.standard_normal((N, S, m))
    gn, gt = point_estimate(n, t, "geomedian")
    for i in range(N):
        x = np.concatenate([n[i], t[i]], axis=1)

        def cost(y, x=x):
            return np.linalg.norm(x - y, axis=1).sum()

        ref = minimize(cost, x[0], method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-12,
                       "maxiter": 40000, "maxfev": 40000}).x  # fmt: skip
        got = np.concatenate([gn[i], gt[i]])
        assert cost(got) <= cost(ref) * (1 + 1e-8)  # within the stopping step
        np.testing.assert_allclose(got, ref, atol=2e-3)
        assert cost(got) < cost(x.mean(axis=0)) - 1e-3
    mn, mt = point_estimate(n, t, "median")
    np.testing.assert_array_equal(mn, np.median(n, axis=1))
    np.testing.assert_array_equal(mt, np.median(t, axis=1))
    an, at = point_estimate(n, t, "mean")
    np.testing.assert_allclose(an, n.mean(axis=1))
    np.testing.assert_allclose(at, t.mean(axis=1))


@pytest.mark.parametrize("point", ["mean", "median", "geomedian"])
def test_every_point_estimate_recovers_the_truth_when_it_is_a_candidate(softhand_finger, point):
    """The posterior a point mass (the truth a candidate, the noise vanishing): every
    point estimate is the true force."""
    fg = softhand_finger
    q = np.array([0.3, 0.4, 0.5])
    normal, tangential, u = [0.0, 0.4, 0.3], [0.0, 0.08, -0.06], [0.5, 0.8, 0.8]
    tau, _ = torques(fg, q, np.array(normal), np.array(tangential), np.array(u))
    cols, _ = _columns(fg, q[None])
    prior = _prior(3, {mask: 1.0 for mask in range(8)}, *EVERYWHERE, scale=0.5)
    post = contact_posterior(cols, tau[None], prior, TorqueNoise(1e-9), draws=50, point=point)
    assert post.point == point
    np.testing.assert_allclose(post.forces[0], normal, atol=1e-6)
    np.testing.assert_allclose(post.tangential[0], tangential, atol=1e-6)


def test_point_option_and_prior_field_are_validated_and_saved(softhand_finger, tmp_path):
    prior = ContactPrior.uninformative(3, force_scale=1.0, noise_std=1e-3)
    with pytest.raises(ParameterError, match="point"):
        hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", point="mode")
    with pytest.raises(ParameterError, match="point"):
        replace(prior, point="mode")
    back = ContactPrior.load(replace(prior, point="geomedian").save(tmp_path / "p.json"))
    assert back.point == "geomedian"
    assert ContactPrior.load(prior.save(tmp_path / "q.json")).point == "mean"
    q = np.array([[0.3, 0.4, 0.5]])
    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", prior=back)
    med = est.estimate(q, 8.0).forces  # the prior's point estimate: the geometric median
    geo = hm.ContactEstimator(
        softhand_finger, P.ligament(), P.r, method="auto", prior=prior, point="geomedian"
    ).estimate(q, 8.0)
    np.testing.assert_array_equal(med, geo.forces)


@pytest.mark.parametrize("solver", ["reference", "compiled"])
def test_mean_residual_is_the_posterior_mean_torque(softhand_finger, rng, solver):
    """For the mean, forces times location is E[n u]: the residual of the returned forces
    at the returned points is the posterior mean torque's, from the moments."""
    if solver == "compiled":
        pytest.importorskip("numba")
    from handmodel.estimation.posterior_compiled import compiled_posterior

    prior = ContactPrior.uninformative(3, force_scale=1.0, noise_std=2e-3)
    q = rng.uniform(0.1, 0.6, (6, 3))
    est = hm.ContactEstimator(
        softhand_finger, P.ligament(), P.r, method="auto", prior=prior, solver=solver
    )
    res = est.estimate(q, 8.0)
    problem = est.build(q, 8.0)
    cols, _ = _columns(softhand_finger, q)
    run = compiled_posterior if solver == "compiled" else contact_posterior
    post = run(cols, problem.tau, prior, TorqueNoise(2e-3))
    mo = post.moments
    want = (
        np.einsum("nik,nk->ni", cols.Na, mo[..., 0])
        + np.einsum("nik,nk->ni", cols.Nb, mo[..., 1])
        + np.einsum("nik,nk->ni", cols.T, mo[..., 2])
        - problem.tau
    )
    np.testing.assert_allclose(res.forces, post.forces, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.residual, want, rtol=0, atol=1e-12)
