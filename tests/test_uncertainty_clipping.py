"""Error bars through the clipping at zero: the rectified Gaussian against Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation._rectified import rectified_moments
from handmodel.estimation.uncertainty import Noise

P = softhand.DEFAULTS
G = (0.0, 0.0, -9.81)
Q = np.radians([20.0, 50.0, 80.0]) / 2
#: Input noise of the Monte Carlo checks: joint angles [rad] and tendon force [N].
SQ, SF = 2e-3, 0.15
#: Monte Carlo draws; the tolerances below follow from their standard errors.
DRAWS = 40_000


@pytest.fixture(scope="module")
def est(softhand_finger):
    return hm.ContactEstimator(softhand_finger, P.ligament(), P.r)


def _tendon_force_for(est, j: int, target: float) -> float:
    """The tendon force [N] that puts the unclipped distal-or-other force ``raw_j`` at
    ``target`` [N] in posture Q (``raw`` is affine in the tendon force)."""
    r0, r1 = (est.estimate(Q, f, G).raw[j] for f in (0.0, 1.0))
    return float((target - r0) / (r1 - r0))


def _monte_carlo(est, f: float, rng) -> np.ndarray:
    """(DRAWS, m) forces of the whole estimator at independently drawn inputs."""
    qs = Q + rng.normal(scale=SQ, size=(DRAWS, 3))
    fs = f + rng.normal(scale=SF, size=DRAWS)
    return est.estimate(qs, fs, G).forces


def _std_error_of_std(x: np.ndarray) -> np.ndarray:
    """Standard error of the sample standard deviation, from the sample's own fourth
    central moment (the distribution is not Gaussian: a point mass at zero)."""
    c = x - x.mean(axis=0)
    m2, m4 = np.mean(c**2, axis=0), np.mean(c**4, axis=0)
    return np.sqrt(np.maximum(m4 - m2**2, 0.0) / len(x)) / (2 * np.sqrt(m2))


@pytest.mark.parametrize(
    "target, label",
    [(-0.08, "clipped"), (0.0, "at zero"), (0.02, "just above zero"), (0.6, "well positive")],
)
def test_rectified_mean_std_bias_match_monte_carlo(est, rng, target, label):
    """The distal force's mean, std and bias under input noise, closed form against
    40 000 draws of the whole estimator. Tolerance: 5 standard errors of the Monte
    Carlo estimate (its own scatter), plus 2 % of the std for the linearisation of raw."""
    j = 2
    f = _tendon_force_for(est, j, target)
    res = est.estimate(Q, f, G, noise=Noise(q=SQ, f=SF))
    assert res.raw[j] == pytest.approx(target, abs=1e-12)
    unc = res.uncertainty
    assert unc.model == "rectified" and unc.rectified.all()
    mc = _monte_carlo(est, f, rng)
    mean, std = mc.mean(axis=0), mc.std(axis=0, ddof=1)
    se_mean = std / np.sqrt(DRAWS)
    se_std = _std_error_of_std(mc)
    lin = 0.02 * unc.raw_std
    np.testing.assert_array_less(np.abs(unc.mean - mean), 5 * se_mean + lin + 1e-12)
    np.testing.assert_array_less(np.abs(unc.std - std), 5 * se_std + lin + 1e-12)
    bias_mc = mean - res.forces
    np.testing.assert_array_less(np.abs(unc.bias - bias_mc), 5 * se_mean + lin + 1e-12)
    np.testing.assert_array_equal(res.std, unc.std)
    if label != "well positive":
        # the clip matters here: the mean and std differ from the linearisation's
        # by far more than the Monte Carlo scatter, and the bias is positive
        assert bias_mc[j] > 10 * se_mean[j] and unc.bias[j] > 0
        lin_std = np.sqrt(res.covariance[j, j])
        assert abs(lin_std - std[j]) > 10 * se_std[j]
    else:
        assert abs(unc.bias[j]) < 1e-6 * unc.std[j]
        assert unc.std[j] == pytest.approx(np.sqrt(res.covariance[j, j]), rel=1e-9)


def test_clipped_force_no_longer_has_zero_std(est):
    """The defect this fixes: a force clipped to zero got std 0 from the linearisation."""
    f = _tendon_force_for(est, 2, -0.05)
    res = est.estimate(Q, f, G, noise=Noise(q=SQ, f=SF))
    assert res.forces[2] == 0.0 and res.covariance[2, 2] == 0.0
    sd = res.uncertainty.raw_std[2]  # raw -0.05 N is about one std below zero
    assert 0.5 < 0.05 / sd < 2
    assert res.std[2] > 0.2 * sd and res.uncertainty.bias[2] > 0.05 * sd


def test_rectified_moments_against_truncated_normal_and_quadrature():
    """The closed form against two independent references: scipy's truncated normal
    (a point mass at zero of weight Q(a) plus a truncated normal of weight Phi(a)) and
    direct quadrature of E[Y] and E[Y^2] over the Gaussian density."""
    from scipy import integrate, stats

    mu = np.array([-6.0, -2.0, -0.3, 0.0, 0.1, 1.0, 4.0, 30.0])
    sigma = 0.7
    mean, std = rectified_moments(mu, sigma)
    for k, m in enumerate(mu):
        p = stats.norm.sf(0.0, m, sigma)
        tn = stats.truncnorm(-m / sigma, np.inf, loc=m, scale=sigma)
        ref_mean = p * tn.mean()
        ref_var = p * (tn.var() + tn.mean() ** 2) - ref_mean**2
        assert mean[k] == pytest.approx(ref_mean, rel=1e-9, abs=1e-300)
        assert std[k] == pytest.approx(np.sqrt(ref_var), rel=1e-6, abs=1e-12)
        if abs(m) < 5:
            pdf = stats.norm(m, sigma).pdf
            e1 = integrate.quad(lambda x, d=pdf: x * d(x), 0, np.inf, epsabs=1e-13)[0]
            e2 = integrate.quad(lambda x, d=pdf: x * x * d(x), 0, np.inf, epsabs=1e-13)[0]
            assert mean[k] == pytest.approx(e1, rel=1e-8)
            assert std[k] == pytest.approx(np.sqrt(e2 - e1**2), rel=1e-7)
    # limits: sigma = 0 is the deterministic clip; far above zero the clip is invisible
    m0, s0 = rectified_moments([-1.0, 0.0, 2.0], 0.0)
    np.testing.assert_array_equal(m0, [0.0, 0.0, 2.0])
    np.testing.assert_array_equal(s0, 0.0)
    m1, s1 = rectified_moments(1e6, 1.0)
    assert m1 == 1e6 and s1 == pytest.approx(1.0, rel=1e-12)


def test_sampled_mode_matches_the_closed_form(est):
    """Noise(samples=S) reruns the estimator on S draws; near the clip it agrees with
    the closed form within its own standard errors."""
    f = _tendon_force_for(est, 2, 0.0)
    closed = est.estimate(Q, f, G, noise=Noise(q=SQ, f=SF)).uncertainty
    S = 20_000
    res = est.estimate(Q, f, G, noise=Noise(q=SQ, f=SF, samples=S, seed=5))
    unc = res.uncertainty
    assert unc.model == "sampled" and unc.samples == S
    se = unc.std / np.sqrt(S)
    lin = 0.02 * closed.raw_std
    np.testing.assert_array_less(np.abs(unc.mean - closed.mean), 5 * se + lin)
    np.testing.assert_array_less(np.abs(unc.std - closed.std), 5 * se + lin)
    # the same seed gives the same draws
    again = est.estimate(Q, f, G, noise=Noise(q=SQ, f=SF, samples=S, seed=5)).uncertainty
    np.testing.assert_array_equal(again.mean, unc.mean)


def test_sampled_mode_with_parameter_noise_and_batches(est):
    """Parameter noise (a model per draw) on two samples at once, every force well
    positive: the sampled std agrees with the linearisation within its standard error
    (5 x std / sqrt(2 S)) plus 2 % for the nonlinearity, and bias = mean - forces."""
    q = np.stack([Q, Q])
    f = [10.0, 10.5]
    sq, sk = 5e-4, 0.002 * np.asarray(P.k)
    lin = est.estimate(q, f, G, noise=Noise(q=sq, parameters={"k": sk}))
    assert np.all(lin.raw > 5 * lin.uncertainty.raw_std)
    S = 400
    res = est.estimate(q, f, G, noise=Noise(q=sq, parameters={"k": sk}, samples=S, seed=1))
    unc = res.uncertainty
    assert unc.mean.shape == unc.std.shape == unc.bias.shape == (2, 3)
    np.testing.assert_allclose(unc.bias, unc.mean - res.forces, rtol=0, atol=1e-15)
    np.testing.assert_array_less(
        np.abs(unc.std - lin.std), 5 * lin.std / np.sqrt(2 * S) + 0.02 * lin.std
    )


def test_other_methods_flag_forces_held_at_zero(softhand_finger):
    """NNLS holds a force at zero by a constraint: no closed form; its zero std is
    flagged as unresolved, and sampling resolves it."""
    e = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="nnls")
    res = e.estimate(Q, 4.0, G, noise=Noise(q=SQ, f=SF))
    unc = res.uncertainty
    assert unc.model == "linear" and not unc.rectified.any()
    zero = res.forces == 0
    assert zero.any()
    np.testing.assert_array_equal(unc.unresolved, zero)
    np.testing.assert_array_equal(unc.bias, 0.0)


def test_noise_samples_validated():
    for bad in (1, -2, 2.5, True):
        with pytest.raises(hm.ParameterError, match="Noise.samples"):
            Noise(q=0.01, samples=bad)
    with pytest.raises(hm.ParameterError, match="Noise.seed"):
        Noise(q=0.01, samples=10, seed=1.5)
