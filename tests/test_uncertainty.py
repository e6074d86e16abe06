"""Covariance of the force estimate by linearisation (handmodel.estimation.uncertainty)."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.uncertainty import Noise

P = softhand.DEFAULTS
#: A posture and tendon force where every paper force is positive (checked below).
Q = np.radians([20.0, 50.0, 80.0]) / 2
F = 10.0


@pytest.fixture
def est(softhand_finger):
    e = hm.ContactEstimator(softhand_finger, P.ligament(), P.r)
    assert np.all(e.estimate(Q, F).raw > 0.05)  # away from the clipping kink
    return e


def test_tendon_force_noise_matches_the_closed_form(est, softhand_finger):
    """lambda = J_r^-T (r f - E): d lambda / d f = J_r^-T r, exactly linear."""
    res = est.estimate(Q, F, noise=Noise(f=0.3))
    v = np.linalg.solve(softhand_finger.reduced_jacobian(Q), np.asarray(P.r))
    np.testing.assert_allclose(res.covariance, 0.09 * np.outer(v, v), rtol=1e-6, atol=1e-14)
    lin_std = np.sqrt(np.diag(res.covariance))
    np.testing.assert_allclose(lin_std, 0.3 * np.abs(v), rtol=1e-6)
    # the std through the clip: below the linear one, as raw is a few std above zero
    assert np.all(res.std <= lin_std) and np.all(res.std > 0.99 * lin_std)


def test_stiffness_noise_matches_the_closed_form(est, softhand_finger):
    """E_i is linear in k_i: d lambda / d k_i = -J_r^-T e_i E_i / k_i."""
    sk = np.array([10.0, 20.0, 15.0])
    res = est.estimate(Q, F, noise=Noise(parameters={"k": sk}))
    E = P.ligament().torque(Q)
    A = softhand_finger.reduced_jacobian(Q)
    D = np.column_stack([-np.linalg.solve(A, np.eye(3)[i]) * E[i] / P.k[i] for i in range(3)])
    np.testing.assert_allclose(res.covariance, D @ np.diag(sk**2) @ D.T, rtol=1e-5, atol=1e-14)


def test_joint_noise_agrees_with_monte_carlo(est, rng):
    sigma = 2e-4  # [rad], small enough for the linearisation
    res = est.estimate(Q, F, noise=Noise(q=sigma))
    samples = Q + rng.normal(scale=sigma, size=(4000, 3))
    mc = np.cov(est.estimate(samples, F).forces.T)
    # Monte Carlo with 4000 draws: a few percent of sampling error
    np.testing.assert_allclose(np.diag(mc), np.diag(res.covariance), rtol=0.1)
    corr = res.covariance / np.outer(res.std, res.std)
    mc_corr = mc / np.sqrt(np.outer(np.diag(mc), np.diag(mc)))
    np.testing.assert_allclose(mc_corr, corr, atol=0.05)


def test_covariance_is_a_covariance_for_every_method(softhand_finger, rng):
    q = rng.uniform(0.1, 0.6, (4, 3))
    noise = Noise(q=0.005, f=0.2, parameters={"P": 0.02, "r": 2e-4})
    for method, kw in (("paper", {}), ("nnls", {}), ("located", {"friction": 0.4})):
        e = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method=method, **kw)
        res = e.estimate(q, 10.0, noise=noise)
        assert res.covariance.shape == (4, 3, 3)
        np.testing.assert_allclose(res.covariance, np.swapaxes(res.covariance, 1, 2))
        assert np.all(np.linalg.eigvalsh(res.covariance) > -1e-12)
        assert res.std.shape == (4, 3)
        # a force clipped to zero (or a phalanx outside the detected contact model)
        # stays zero under small perturbations: no variance in the linearisation
        # (the clip itself: tests/test_uncertainty_clipping.py)
        zero = res.raw < -1e-3 if method != "located" else res.details.levels == ""
        lin_var = np.diagonal(res.covariance, axis1=1, axis2=2)
        assert np.all(lin_var[zero] < 1e-12)


def test_no_noise_no_covariance(est):
    assert est.estimate(Q, F).covariance is None
    assert est.estimate(Q, F).std is None
    res = est.estimate(Q, F, noise=Noise())
    np.testing.assert_array_equal(res.covariance, np.zeros((3, 3)))


def test_bad_noise_is_named(est):
    with pytest.raises(hm.ParameterError, match="Noise.q"):
        Noise(q=-0.1)
    with pytest.raises(hm.ParameterError, match="Noise.f"):
        Noise(f=float("nan"))
    with pytest.raises(hm.ParameterError, match="'stiff'"):
        est.estimate(Q, F, noise=Noise(parameters={"stiff": 1.0}))
    with pytest.raises(hm.ParameterError, match="Noise.q has 2 values"):
        est.estimate(Q, F, noise=Noise(q=[0.1, 0.1]))
    with pytest.raises(hm.ParameterError, match="Noise"):
        est.estimate(Q, F, noise={"q": 0.1})
