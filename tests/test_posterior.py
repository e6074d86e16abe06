"""The posterior over contact explanations (method "auto") against independent references.

* orthant probabilities against SciPy's multivariate normal distribution function;
* the marginal likelihood of one hypothesis against numerical integration over the
  forces (1-D and 2-D);
* exact recovery when the true explanation is a candidate and the noise vanishes, on
  torques built point by point (tests/_relaxed_cases.py) and on quasi-static equilibria;
* calibration on data drawn from the prior itself: 90 % intervals cover about 90 %.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from _relaxed_cases import torques
from scipy import integrate
from scipy.stats import multivariate_normal

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation._orthant import log_orthant
from handmodel.estimation.methods.auto import PosteriorDetails, prior_for
from handmodel.estimation.posterior import TorqueNoise, contact_posterior, log_evidence
from handmodel.estimation.prior import BUNDLED_PRIORS, ContactPrior, bundled_prior
from handmodel.estimation.relaxed import surface_columns
from handmodel.exceptions import HandModelWarning, ParameterError

P = softhand.DEFAULTS


def _prior(m, subsets, locations, ratios, scale=0.6, noise=1e-3):
    """A prior with the given subset probabilities {mask: p} and candidate grids (one
    list for every phalanx, or one row per phalanx)."""
    p = np.zeros(2**m)
    for mask, w in subsets.items():
        p[mask] = w
    loc = np.asarray(locations, float)
    rat = np.asarray(ratios, float)
    loc = np.tile(loc, (m, 1)) if loc.ndim == 1 else loc
    rat = np.tile(rat, (m, 1)) if rat.ndim == 1 else rat
    return ContactPrior(
        p / p.sum(),
        loc,
        np.full(loc.shape, 1 / loc.shape[1]),
        rat,
        np.full(rat.shape, 1 / rat.shape[1]),
        np.full(m, scale),
        noise,
    )


def _columns(finger, q):
    est = hm.ContactEstimator(finger, P.ligament(), P.r, method="located")
    problem = est.build(q, 8.0)
    return surface_columns(finger, problem.q, est.surfaces, problem.A), est


def _synthetic_columns(rng, N, n, m):
    """Random surface columns: only Na, Nb, T enter the posterior."""
    z = np.zeros((N, m, 3))
    return SimpleNamespace(
        Na=rng.normal(size=(N, n, m)) * 0.01,
        Nb=rng.normal(size=(N, n, m)) * 0.01,
        T=rng.normal(size=(N, n, m)) * 0.005,
        a=z,
        b=z,
        normals=z,
        tangents=z,
        anchor=np.full(m, 0.5),
    )


# ---------------------------------------------------------------------- orthant
@pytest.mark.parametrize("k", [1, 2, 3])
def test_orthant_probability_matches_scipy(k):
    rng = np.random.default_rng(k)
    means, covs, refs = [], [], []
    while len(refs) < 15:
        B = rng.normal(size=(k, k))
        C = B @ B.T + 0.05 * np.eye(k)
        m = rng.normal(size=k) * 1.5
        ref = multivariate_normal(mean=-m, cov=C, abseps=1e-7, releps=1e-6).cdf(np.zeros(k))
        if ref > 1e-2:
            means.append(m), covs.append(C), refs.append(ref)
    got = np.exp(log_orthant(np.array(means), np.array(covs)))
    np.testing.assert_allclose(got, refs, rtol={1: 1e-6, 2: 1e-6, 3: 5e-3}[k])


# ---------------------------------------------------------------------- likelihood
def test_marginal_likelihood_of_one_contact_matches_quadrature(rng):
    cols = _synthetic_columns(rng, 1, 3, 1)
    prior = _prior(1, {1: 1.0}, [0.3], [0.2], scale=0.7)
    noise = 0.004
    a = 0.7 * cols.Na[0, :, 0] + 0.3 * cols.Nb[0, :, 0] + 0.2 * cols.T[0, :, 0]
    tau = (a * 0.5 + rng.normal(size=3) * noise)[None]

    def integrand(x):
        r = tau[0] - a * x
        like = np.exp(-0.5 * r @ r / noise**2) / (2 * math.pi * noise**2) ** 1.5
        return like * 2 * np.exp(-0.5 * x**2 / 0.7**2) / math.sqrt(2 * math.pi * 0.7**2)

    ref, _ = integrate.quad(integrand, 0, 10, points=[0.5], epsabs=0, epsrel=1e-11, limit=200)
    got = log_evidence(cols, tau, prior, TorqueNoise(noise))
    np.testing.assert_allclose(got, [math.log(ref)], rtol=0, atol=1e-8)


def test_marginal_likelihood_of_two_contacts_matches_quadrature(rng):
    cols = _synthetic_columns(rng, 1, 3, 2)
    prior = _prior(2, {3: 1.0}, [0.6], [-0.1], scale=0.5)
    noise = 0.003
    A = 0.4 * cols.Na[0] + 0.6 * cols.Nb[0] - 0.1 * cols.T[0]  # (3, 2)
    tau = (A @ [0.4, 0.05] + rng.normal(size=3) * noise)[None]

    def integrand(y, x):
        r = tau[0] - A @ [x, y]
        like = np.exp(-0.5 * r @ r / noise**2) / (2 * math.pi * noise**2) ** 1.5
        prior_xy = 4 * np.exp(-0.5 * (x * x + y * y) / 0.25) / (2 * math.pi * 0.25)
        return like * prior_xy

    ref, _ = integrate.dblquad(integrand, 0, 4, 0, 4, epsabs=0, epsrel=1e-9)
    got = log_evidence(cols, tau, prior, TorqueNoise(noise))
    np.testing.assert_allclose(got, [math.log(ref)], rtol=0, atol=1e-5)


def test_probabilities_sum_to_one(rng):
    cols = _synthetic_columns(rng, 20, 3, 3)
    prior = ContactPrior.uninformative(3, force_scale=0.5, noise_std=2e-3)
    tau = rng.normal(size=(20, 3)) * 0.01
    post = contact_posterior(cols, tau, prior, TorqueNoise(2e-3), draws=50)
    np.testing.assert_allclose(post.subsets.sum(axis=1), 1.0, atol=1e-12)
    assert np.all((post.probability >= 0) & (post.probability <= 1))
    # a phalanx's probability is the mass of the subsets it belongs to
    masks = np.arange(8)
    for j in range(3):
        np.testing.assert_allclose(
            post.probability[:, j], post.subsets[:, (masks >> j) & 1 == 1].sum(axis=1)
        )
    assert np.all(post.interval[..., 0] <= post.interval[..., 1])


# ---------------------------------------------------------------------- exact recovery
#: Candidates: positions 0.3 and 0.8, ratios -0.2, 0, 0.2 on every phalanx; or, for a
#: proximal contact (which only the first torque sees, so that its position, ratio and
#: magnitude trade off), one candidate there.
EVERYWHERE = ([0.3, 0.8], [-0.2, 0.0, 0.2])
ONE_PROXIMAL = (
    [[0.3, 0.3], [0.3, 0.8], [0.3, 0.8]],
    [[0.0, 0.0, 0.0], [-0.2, 0.0, 0.2], [-0.2, 0.0, 0.2]],
)


@pytest.mark.parametrize(
    "normal, tangential, u, grids",
    [
        ([0.0, 0.0, 0.6], [0.0, 0.0, 0.12], [0.5, 0.5, 0.3], EVERYWHERE),  # one, inclined
        ([0.0, 0.4, 0.3], [0.0, 0.08, -0.06], [0.5, 0.8, 0.8], EVERYWHERE),  # two
        ([0.5, 0.0, 0.3], [0.0, 0.0, -0.06], [0.3, 0.5, 0.8], ONE_PROXIMAL),
    ],
)
def test_exact_recovery_when_the_truth_is_a_candidate(
    softhand_finger, normal, tangential, u, grids
):
    """One explanation among the candidates fits the torques with fewer contacts than
    coordinates; as the noise vanishes the posterior concentrates on it."""
    fg = softhand_finger
    q = np.array([0.3, 0.4, 0.5])
    tau, _ = torques(fg, q, np.array(normal), np.array(tangential), np.array(u))
    cols, _ = _columns(fg, q[None])
    every = {mask: 1.0 for mask in range(8)}
    prior = _prior(3, every, *grids, scale=0.5)
    post = contact_posterior(cols, tau[None], prior, TorqueNoise(1e-9), draws=50)
    touching = np.array(normal) > 0
    # the other explanations' mass vanishes with the noise (their Occam factor ~ std)
    np.testing.assert_allclose(post.probability[0], touching.astype(float), atol=1e-6)
    np.testing.assert_allclose(post.forces[0], normal, atol=1e-6)
    np.testing.assert_allclose(post.tangential[0], tangential, atol=1e-6)
    np.testing.assert_allclose(post.location[0, touching], np.array(u)[touching], atol=1e-12)
    np.testing.assert_allclose(post.interval[0, :, 0], normal, atol=1e-6)
    np.testing.assert_allclose(post.interval[0, :, 1], normal, atol=1e-6)


def test_auto_recovers_a_quasistatic_equilibrium_exactly(softhand_finger):
    """Forces at candidate positions and ratios, settled by the quasi-static solver."""
    from handmodel.estimation.relaxed import phalanx_surfaces
    from handmodel.sim import Loads, QuasiStaticSolver

    fg = softhand_finger
    surfaces = phalanx_surfaces(fg)
    normal = np.array([[0.4, 0.0, 0.25], [0.0, 0.3, 0.0]])
    tangential = np.array([[0.0, 0.0, 0.05], [0.0, -0.06, 0.0]])
    u = np.array([[0.3, 0.3, 0.8], [0.8, 0.8, 0.3]])
    points = np.stack([s.point(u[:, k]) for k, s in enumerate(surfaces)], axis=1)
    loads = Loads.from_contact_forces(fg, normal, tangential, point=points)
    eq = QuasiStaticSolver(fg, P.ligament(), P.r).equilibrium(np.array([6.0, 7.0]), loads)
    assert np.all(eq.converged) and np.all(eq.interior)
    prior = _prior(3, {m: 1.0 for m in range(8) if m != 7}, *ONE_PROXIMAL)
    est = hm.ContactEstimator(
        fg, P.ligament(), P.r, method="auto", prior=prior, torque_noise=1e-9, draws=20
    )
    res = est.estimate(eq.q, np.array([6.0, 7.0]))
    assert isinstance(res.details, PosteriorDetails)
    np.testing.assert_allclose(res.forces, normal, atol=1e-6)
    np.testing.assert_allclose(res.details.tangential, tangential, atol=1e-6)
    np.testing.assert_allclose(res.details.probability, (normal > 0).astype(float), atol=1e-6)
    assert np.all(res.is_consistent(1e-6))


# ---------------------------------------------------------------------- calibration
def test_credible_intervals_cover_on_data_drawn_from_the_prior(softhand_finger):
    """Where the model is right (torques drawn from the prior and the noise), the 90 %
    intervals cover about 90 % of the true forces, and the contact probabilities are
    calibrated on average."""
    fg = softhand_finger
    rng = np.random.default_rng(3)
    N = 300
    prior = _prior(3, {1: 0.2, 4: 0.3, 5: 0.3, 6: 0.1, 7: 0.1}, [0.2, 0.7], [-0.3, 0.3], 0.5)
    noise = 2e-3
    q = rng.uniform(0.1, 0.6, size=(N, 3))
    cols, _ = _columns(fg, q)
    masks = rng.choice(8, size=N, p=prior.subsets)
    on = ((masks[:, None] >> np.arange(3)) & 1).astype(bool)
    n = np.abs(rng.normal(0, 0.5, (N, 3))) * on
    u = prior.locations[0][rng.integers(0, 2, (N, 3))]
    g = prior.ratios[0][rng.integers(0, 2, (N, 3))]
    A = (1 - u)[:, None, :] * cols.Na + u[:, None, :] * cols.Nb + g[:, None, :] * cols.T
    tau = np.einsum("sij,sj->si", A, n) + rng.normal(0, noise, (N, 3))
    post = contact_posterior(cols, tau, prior, TorqueNoise(noise), draws=400, seed=1)
    lo, hi = post.interval[..., 0], post.interval[..., 1]
    covered = (n >= lo - 1e-12) & (n <= hi + 1e-12)
    assert 0.86 <= covered.mean() <= 0.95, covered.mean()
    # touching phalanges alone (no point mass at zero to help)
    assert 0.83 <= covered[on].mean() <= 0.96, covered[on].mean()
    # probabilities: the mean predicted equals the observed frequency within noise
    assert abs(post.probability.mean() - on.mean()) < 0.03


# ---------------------------------------------------------------------- the method
def test_auto_is_registered_with_validated_options(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", draws=20)
    res = est.estimate(np.array([0.3, 0.4, 0.5]), 8.0)
    assert res.forces.shape == (3,) and np.all(res.forces >= 0)
    assert res.details.probability.shape == (3,) and res.details.interval.shape == (3, 2)
    np.testing.assert_allclose(
        res.vectors, res.forces[:, None] * res.directions + res.details.tangential_vectors
    )
    for bad, word in (
        ({"level": 1.5}, "level"),
        ({"draws": 3}, "draws"),
        ({"seed": -1}, "seed"),
        ({"torque_noise": -1.0}, "torque_noise"),
        ({"prior": "nosuchdesign"}, "prior"),
    ):
        with pytest.raises(ParameterError, match=word):
            hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", **bad)


def test_auto_is_not_linearised_it_states_its_own_intervals(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", draws=20)
    with pytest.raises(ParameterError, match="details.interval"):
        est.estimate(np.array([0.3, 0.4, 0.5]), 8.0, noise=hm.Noise(q=0.01))


def test_a_prior_for_another_finger_is_refused(softhand_finger):
    prior = ContactPrior.uninformative(2)
    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", prior=prior)
    with pytest.raises(ParameterError, match="2 phalanges, the finger has 3"):
        est.estimate(np.array([0.3, 0.4, 0.5]), 8.0)


def test_the_default_prior_is_the_shipped_one_of_the_finger(softhand_finger):
    assert prior_for(softhand_finger).source == bundled_prior("softhand").source
    long = softhand.finger(L=0.02)
    assert prior_for(long).source == bundled_prior("softhand_long").source
    other = softhand.finger(L=0.05)
    with pytest.warns(HandModelWarning, match=r"no shipped prior .*\[50.0, 50.0, 50.0\] mm"):
        assert prior_for(other).source.startswith("uninformative")


# ---------------------------------------------------------------------- the prior
def test_shipped_priors_load_and_say_where_they_come_from():
    for design in BUNDLED_PRIORS:
        p = bundled_prior(design)
        assert "simulated" in p.source and p.phalanges == len(p.lengths)
        np.testing.assert_allclose(p.subsets.sum(), 1.0)
        assert p.noise_std > 0 and p.lengths is not None


def test_prior_round_trips_and_refuses_bad_values(tmp_path):
    p = ContactPrior.uninformative(3, force_scale=0.7)
    back = ContactPrior.load(p.save(tmp_path / "p.json"))
    assert back.to_dict() == p.to_dict()
    with pytest.raises(ParameterError, match="sum to 1"):
        ContactPrior(np.full(8, 0.2), p.locations, p.location_weights, p.ratios,
                     p.ratio_weights, p.force_scale, 1e-3)  # fmt: skip
    with pytest.raises(ParameterError, match="more than 3"):
        ContactPrior.uninformative(4).__class__(
            np.full(16, 1 / 16), np.full((4, 1), 0.5), np.ones((4, 1)), np.zeros((4, 1)),
            np.ones((4, 1)), np.ones(4), 1e-3,
        )  # fmt: skip
    with pytest.raises(ParameterError, match="noise_std"):
        ContactPrior.uninformative(3, noise_std=0.0)
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "handmodel.auto_prior/1"}')
    with pytest.raises(ParameterError, match="missing key"):
        ContactPrior.load(bad)
    bad.write_text("not json")
    with pytest.raises(ParameterError, match="cannot read"):
        ContactPrior.load(bad)
