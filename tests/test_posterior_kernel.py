"""The compiled ``"auto"`` posterior against the NumPy path and independent references.

* the special functions are SciPy's, value for value;
* the compiled orthant probabilities equal the NumPy path's (every branch);
* contact probabilities, subset probabilities and log evidence equal the NumPy path's
  to 1e-10, on torques drawn from the shipped prior and from priors with a noise
  mixture and subset force scales;
* the posterior means (Monte Carlo, other random numbers) against the exact mean of a
  truncated Gaussian (one force: closed form; two forces: quadrature) and against the
  NumPy path's within their Monte Carlo error;
* a sample's draws repeat and do not depend on its batch; the solver option and the
  fallback without numba.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, special
from test_posterior import _prior, _synthetic_columns

pytest.importorskip("numba")

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation import _orthant, posterior_compiled
from handmodel.estimation.posterior import TorqueNoise, contact_posterior
from handmodel.estimation.posterior_compiled import (
    compiled_posterior,
    hypothesis_arrays,
)
from handmodel.estimation.prior import ContactPrior, bundled_prior
from handmodel.exceptions import OptionalDependencyError, ParameterError

P = softhand.DEFAULTS


def _from_prior(rng, cols, prior, noise_std):
    """Torques of hypotheses drawn from ``prior``: half-normal forces, Gaussian noise."""
    hyp = hypothesis_arrays(prior)
    p = np.exp(hyp.log_prior)
    h = rng.choice(len(p), len(cols.Na), p=p / p.sum())
    B = np.concatenate([cols.Na, cols.Nb, cols.T], axis=2)
    tau = rng.normal(size=(len(h), B.shape[1])) * noise_std
    for s, hs in enumerate(h):
        for c in range(hyp.k[hs]):
            col = sum(hyp.weight[hs, c, t] * B[s, :, hyp.index[hs, c, t]] for t in range(3))
            tau[s] += abs(rng.normal()) * math.sqrt(hyp.variance[hs, c]) * col
    return tau


def _mixture_prior():
    p = bundled_prior("softhand")
    sfs = np.tile(p.force_scale, (8, 1)) * np.linspace(0.5, 1.5, 8)[:, None]
    return ContactPrior(
        p.subsets, p.locations, p.location_weights, p.ratios, p.ratio_weights,
        p.force_scale, p.noise_std, p.friction_range, "test", None,
        (0.5, 1.0, 3.0), (0.3, 0.5, 0.2), sfs,
    )  # fmt: skip


# ---------------------------------------------------------------------- primitives
def test_special_functions_are_scipys():
    import numba as nb

    from handmodel.estimation import _special_nb as sn

    @nb.njit
    def values(x, p):
        out = np.empty((4, len(x)))
        for i in range(len(x)):
            out[0, i], out[1, i] = sn.ndtr(x[i]), sn.log_ndtr(x[i])
            out[2, i], out[3, i] = sn.ndtri(p[i]), sn.owens_t(x[i], 0.3 * x[i] + 0.1)
        return out

    x = np.linspace(-40, 8, 97)
    p = 0.5 * special.erfc(-x / math.sqrt(2.0))
    got = values(x, p)
    np.testing.assert_array_equal(got[0], special.ndtr(x))
    np.testing.assert_array_equal(got[1], special.log_ndtr(x))
    np.testing.assert_array_equal(got[2], special.ndtri(p))
    np.testing.assert_array_equal(got[3], special.owens_t(x, 0.3 * x + 0.1))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_compiled_orthant_equals_the_numpy_path(k, rng):
    import numba as nb

    from handmodel.estimation import _orthant_kernel as ok

    @nb.njit
    def batch(mean, cov, k):
        om, oc, inner = np.empty(3), np.empty((3, 3)), np.empty(16)
        out = np.empty((2, mean.shape[0]))
        for i in range(mean.shape[0]):
            out[0, i] = ok.log_orthant(mean[i], cov[i], k, om, oc, inner)
            out[1, i] = ok.upper_bound(mean[i], cov[i], k)
        return out

    M = 400
    B = rng.normal(size=(M, k, k))
    cov = B @ np.swapaxes(B, 1, 2) + 0.05 * np.eye(k)
    # every branch: nearly certain, moderate, and deep in the tails
    mean = rng.normal(size=(M, k)) * np.repeat([0.5, 3.0, 12.0, 40.0], M // 4)[:, None]
    mean3 = np.zeros((M, 3))
    cov3 = np.tile(np.eye(3), (M, 1, 1))
    mean3[:, :k], cov3[:, :k, :k] = mean, cov
    got = batch(mean3, cov3, k)
    ref = _orthant.log_orthant(mean, cov)
    np.testing.assert_allclose(got[0], ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got[1], _orthant.upper_bound(mean, cov), rtol=1e-14, atol=0)


# ---------------------------------------------------------------------- posterior
@pytest.mark.parametrize("which", ["shipped", "mixture", "uninformative"])
def test_probabilities_and_evidence_equal_the_numpy_path(which, rng):
    prior = {
        "shipped": bundled_prior("softhand"),
        "mixture": _mixture_prior(),
        "uninformative": ContactPrior.uninformative(3, force_scale=0.5, noise_std=2e-3),
    }[which]
    N = 40 if which != "uninformative" else 12
    cols = _synthetic_columns(rng, N, 3, 3)
    noise = TorqueNoise(prior.noise_std, prior.noise_scales, prior.noise_weights)
    tau = _from_prior(rng, cols, prior, prior.noise_std)
    got = compiled_posterior(cols, tau, prior, noise, draws=20)
    ref = contact_posterior(cols, tau, prior, noise, draws=20)
    np.testing.assert_allclose(got.log_evidence, ref.log_evidence, rtol=0, atol=1e-10)
    np.testing.assert_allclose(got.probability, ref.probability, rtol=0, atol=1e-10)
    np.testing.assert_allclose(got.subsets, ref.subsets, rtol=0, atol=1e-10)
    np.testing.assert_allclose(got.draw_mass, ref.draw_mass, rtol=0, atol=1e-10)


def _truncated_mean_1d(m, s):
    a = m / s
    return m + s * math.exp(-0.5 * a * a) / math.sqrt(2 * math.pi) / special.ndtr(a)


def test_one_force_mean_is_the_truncated_gaussian_mean(rng):
    """One hypothesis, one force: the posterior of ``n`` is ``N(m, v)`` on ``n >= 0``
    (``v = 1 / (1 / d + a.a / s^2)``, ``m = v a.tau / s^2``), mean in closed form."""
    cols = _synthetic_columns(rng, 6, 3, 1)
    prior = _prior(1, {0: 0.0, 1: 1.0}, [0.3], [0.2], scale=0.7, noise=4e-3)
    a = 0.7 * cols.Na[:, :, 0] + 0.3 * cols.Nb[:, :, 0] + 0.2 * cols.T[:, :, 0]
    x = np.array([0.8, 0.3, 0.05, 0.0, 0.0, 0.0])  # some posteriors mostly below zero
    tau = a * x[:, None] + rng.normal(size=(6, 3)) * 4e-3
    tau[3:] -= a[3:] * 0.2
    S = 4000
    post = compiled_posterior(cols, tau, prior, TorqueNoise(4e-3), draws=S)
    for s in range(6):
        v = 1 / (1 / 0.49 + a[s] @ a[s] / 16e-6)
        m = v * (a[s] @ tau[s]) / 16e-6
        exact = _truncated_mean_1d(m, math.sqrt(v))
        sd = math.sqrt(v)  # bounds the truncated law's standard deviation
        assert abs(post.forces[s, 0] - exact) < 5 * sd / math.sqrt(S), (s, m, v)


def test_two_force_mean_is_the_truncated_gaussian_mean_by_quadrature(rng):
    """Two forces (the Gibbs chain's case where rejection fails): the mean of the
    truncated posterior by 2-D quadrature."""
    cols = _synthetic_columns(rng, 3, 3, 2)
    prior = _prior(2, {3: 1.0}, [0.6], [-0.1], scale=0.5, noise=3e-3)
    A = 0.4 * cols.Na + 0.6 * cols.Nb - 0.1 * cols.T  # (N, 3, 2)
    tau = np.einsum("sij,sj->si", A, [[0.4, 0.05], [0.02, 0.3], [0.0, 0.0]])
    tau += rng.normal(size=tau.shape) * 3e-3
    S = 6000
    post = compiled_posterior(cols, tau, prior, TorqueNoise(3e-3), draws=S)
    for s in range(3):
        Lam = np.eye(2) / 0.25 + A[s].T @ A[s] / 9e-6
        cov = np.linalg.inv(Lam)
        m = cov @ A[s].T @ tau[s] / 9e-6

        def dens(y, x, c=None, m=m, Lam=Lam):
            d = np.array([x, y]) - m
            return math.exp(-0.5 * d @ Lam @ d) * (1.0 if c is None else (x, y)[c])

        hi = [max(m[i], 0) + 8 * math.sqrt(cov[i, i]) for i in range(2)]
        Z = integrate.dblquad(dens, 0, hi[0], 0, hi[1], epsrel=1e-8)[0]
        for c in range(2):
            exact = integrate.dblquad(dens, 0, hi[0], 0, hi[1], args=(c,), epsrel=1e-8)[0] / Z
            sd = math.sqrt(cov[c, c])
            assert abs(post.forces[s, c] - exact) < 6 * sd / math.sqrt(S / 4), (s, c)


def test_means_agree_with_the_numpy_path_within_monte_carlo_error(rng):
    """Both paths' means over seeds, their Monte Carlo errors measured over the seeds."""
    prior = bundled_prior("softhand")
    noise = TorqueNoise(prior.noise_std, prior.noise_scales, prior.noise_weights)
    cols = _synthetic_columns(rng, 15, 3, 3)
    tau = _from_prior(rng, cols, prior, prior.noise_std)
    S, seeds = 1000, 8
    runs = [compiled_posterior(cols, tau, prior, noise, draws=S, seed=k) for k in range(seeds)]
    refs = [contact_posterior(cols, tau, prior, noise, draws=S, seed=k) for k in range(seeds)]
    for field in ("forces", "tangential"):
        got = np.stack([getattr(r, field) for r in runs])
        ref = np.stack([getattr(r, field) for r in refs])
        se = np.sqrt((got.var(axis=0, ddof=1) + ref.var(axis=0, ddof=1)) / seeds)
        assert np.all(np.abs(got.mean(axis=0) - ref.mean(axis=0)) < 5 * se + 1e-6), field


@pytest.mark.parametrize("point", ["median", "geomedian"])
def test_point_estimates_agree_with_the_numpy_path_and_come_from_the_kept_draws(point, rng):
    """The compiled median and geometric median over seeds against the NumPy path's;
    in blocks of POINT_BLOCK samples (set small here) equal to the whole batch; their
    moments (and so probabilities, location) those of the mean run with the same seed."""
    prior = bundled_prior("softhand")
    noise = TorqueNoise(prior.noise_std, prior.noise_scales, prior.noise_weights)
    cols = _synthetic_columns(rng, 15, 3, 3)
    tau = _from_prior(rng, cols, prior, prior.noise_std)
    S, seeds = 1000, 8
    runs = [
        compiled_posterior(cols, tau, prior, noise, draws=S, seed=k, point=point)
        for k in range(seeds)
    ]
    refs = [
        contact_posterior(cols, tau, prior, noise, draws=S, seed=k, point=point)
        for k in range(seeds)
    ]
    for field in ("forces", "tangential"):
        got = np.stack([getattr(r, field) for r in runs])
        ref = np.stack([getattr(r, field) for r in refs])
        se = np.sqrt((got.var(axis=0, ddof=1) + ref.var(axis=0, ddof=1)) / seeds)
        assert np.all(np.abs(got.mean(axis=0) - ref.mean(axis=0)) < 5 * se + 1e-6), field
    mean = compiled_posterior(cols, tau, prior, noise, draws=S, seed=0)
    np.testing.assert_array_equal(runs[0].moments, mean.moments)
    np.testing.assert_array_equal(runs[0].location, mean.location)
    assert runs[0].point == point and np.any(runs[0].forces != mean.forces)


def test_point_estimates_in_blocks_equal_the_whole_batch(monkeypatch, rng):
    prior = bundled_prior("softhand")
    noise = TorqueNoise(prior.noise_std)
    cols = _synthetic_columns(rng, 23, 3, 3)
    tau = _from_prior(rng, cols, prior, prior.noise_std)
    whole = compiled_posterior(cols, tau, prior, noise, draws=40, point="geomedian")
    monkeypatch.setattr(posterior_compiled, "POINT_BLOCK", 5)
    blocks = compiled_posterior(cols, tau, prior, noise, draws=40, point="geomedian")
    for field in ("forces", "tangential", "interval", "subsets", "moments"):
        np.testing.assert_array_equal(getattr(blocks, field), getattr(whole, field))


def test_draws_repeat_whatever_the_batch_and_the_seed_changes_them(rng):
    prior = bundled_prior("softhand")
    noise = TorqueNoise(prior.noise_std)
    cols = _synthetic_columns(rng, 80, 3, 3)
    tau = _from_prior(rng, cols, prior, prior.noise_std)
    whole = compiled_posterior(cols, tau, prior, noise, draws=30)
    part = compiled_posterior(_rows(cols, slice(50, 80)), tau[50:], prior, noise, draws=30)
    serial = compiled_posterior(cols, tau, prior, noise, draws=30, threads=False)
    np.testing.assert_array_equal(part.forces, whole.forces[50:])
    np.testing.assert_array_equal(part.interval, whole.interval[50:])
    np.testing.assert_array_equal(serial.forces, whole.forces)
    other = compiled_posterior(cols, tau, prior, noise, draws=30, seed=1)
    assert np.any(other.forces != whole.forces)
    np.testing.assert_array_equal(other.probability, whole.probability)


def _rows(cols, sl):
    from types import SimpleNamespace

    return SimpleNamespace(**{k: getattr(cols, k)[sl] for k in ("Na", "Nb", "T")})


# ---------------------------------------------------------------------- method option
def test_auto_runs_the_compiled_solver_unless_told(softhand_finger, rng):
    q = rng.uniform(0.2, 1.0, (30, 3))
    out = {}
    for solver in ("auto", "compiled", "reference"):
        est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", solver=solver)
        out[solver] = est.estimate(q, 6.0)
    np.testing.assert_array_equal(out["auto"].forces, out["compiled"].forces)
    a, b = out["compiled"].details, out["reference"].details
    np.testing.assert_allclose(a.probability, b.probability, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.log_evidence, b.log_evidence, rtol=0, atol=1e-10)
    with pytest.raises(ParameterError, match="solver"):
        hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", solver="fast")


def test_without_numba_auto_falls_back_and_compiled_is_refused(monkeypatch):
    monkeypatch.setattr(posterior_compiled, "compiled_reason", lambda: "numba is not available")
    assert posterior_compiled.resolve("auto") == "reference"
    with pytest.raises(OptionalDependencyError, match="numba"):
        posterior_compiled.resolve("compiled")


def test_a_three_force_orthant_far_in_the_tail_is_stable_and_right():
    """A posterior met on a real grasp: its orthant probability, about e^-53, used to
    jump between e^-49 and e^-702 under round-off (the inner closed form cancelling);
    both paths now agree with SciPy's and with themselves perturbed."""
    import numba as nb
    from scipy.stats import multivariate_normal

    from handmodel.estimation import _orthant_kernel as ok

    m = np.array([0.31597676, -0.24094948, -0.08817891])
    c = np.array(
        [
            [0.00563436, -0.00387674, 0.00192447],
            [-0.00387674, 0.00343294, -0.00168045],
            [0.00192447, -0.00168045, 0.00137903],
        ]
    )
    ref = math.log(
        multivariate_normal(mean=-m, cov=c, abseps=1e-30, releps=1e-6, maxpts=10**6).cdf(
            np.zeros(3)
        )
    )
    got = np.array(
        [_orthant.log_orthant((m * (1 + e))[None], c[None])[0] for e in (0, 1e-15, -1e-15)]
    )
    assert np.ptp(got) < 1e-9
    assert abs(got[0] - ref) < 1e-3 * abs(ref)
    one = nb.njit(
        lambda m, c: ok.log_orthant(m, c, 3, np.empty(3), np.empty((3, 3)), np.empty(16))
    )
    assert abs(one(m, c) - got[0]) < 1e-10


# ---------------------------------------------------------------------- stream
@pytest.mark.parametrize("point", [None, "mean", "median"])
def test_the_stream_equals_the_batch_sample_by_sample(softhand_finger, rng, point):
    """``point=None``: the shipped prior's own point estimate (the geometric median)."""
    from handmodel.estimation.auto_stream import AutoStreamingEstimator

    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", point=point)
    q = rng.uniform(0.2, 1.0, (12, 3))
    f = rng.uniform(2.0, 10.0, 12)
    g = np.array([0.0, -9.81, 0.0])
    batch = est.estimate(q, f, g)
    stream = AutoStreamingEstimator(est)
    for s in range(12):
        forces = stream.update(q[s], f[s], g)
        np.testing.assert_allclose(stream.tau, batch.tau[s], rtol=1e-12, atol=1e-14)
        d = batch.details
        np.testing.assert_allclose(stream.probability, d.probability[s], rtol=0, atol=1e-9)
        np.testing.assert_allclose(stream.subsets, d.subsets[s], rtol=0, atol=1e-9)
        assert abs(stream.log_evidence - d.log_evidence[s]) < 1e-9
        if np.array_equal(stream.tau, batch.tau[s]):  # the same bits: the same draws
            np.testing.assert_allclose(forces, batch.forces[s], rtol=1e-12, atol=1e-15)
            tangential = batch.details.tangential[s]
            np.testing.assert_allclose(stream.tangential, tangential, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(stream.interval, d.interval[s], rtol=1e-12, atol=1e-15)


def test_the_stream_refuses_other_methods_and_the_reference_solver(softhand_finger):
    from handmodel.estimation.auto_stream import AutoStreamingEstimator

    with pytest.raises(ParameterError, match="method='auto'"):
        AutoStreamingEstimator(hm.ContactEstimator(softhand_finger, P.ligament(), P.r))
    est = hm.ContactEstimator(
        softhand_finger, P.ligament(), P.r, method="auto", solver="reference"
    )
    with pytest.raises(ParameterError, match="compiled"):
        AutoStreamingEstimator(est)
