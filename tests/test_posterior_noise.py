"""The "auto" posterior's heavier-tailed noise and subset-conditioned force scales,
against independent references (the Gaussian case and numerical integration)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import integrate
from scipy.special import logsumexp
from test_posterior import _prior, _synthetic_columns

from handmodel.estimation.posterior import TorqueNoise, contact_posterior, log_evidence
from handmodel.estimation.prior import ContactPrior
from handmodel.exceptions import ParameterError


def test_a_scale_mixture_is_the_weighted_sum_of_its_gaussians(rng):
    """p(tau) under ``sum_c w_c N(0, (s_c std)^2)`` is ``sum_c w_c p(tau | s_c std)``."""
    cols = _synthetic_columns(rng, 12, 3, 3)
    prior = ContactPrior.uninformative(3, force_scale=0.5, noise_std=2e-3)
    tau = rng.normal(size=(12, 3)) * 0.004
    mix = TorqueNoise(2e-3, (1.0, 4.0), (0.7, 0.3))
    got = log_evidence(cols, tau, prior, mix)
    parts = [log_evidence(cols, tau, prior, TorqueNoise(2e-3 * s)) for s in (1.0, 4.0)]
    want = logsumexp(np.stack(parts) + np.log([[0.7], [0.3]]), axis=0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # a component of weight 0 changes nothing
    same = log_evidence(cols, tau, prior, TorqueNoise(2e-3, (1.0, 9.0), (1.0, 0.0)))
    np.testing.assert_allclose(same, parts[0], rtol=0, atol=1e-12)
    post = contact_posterior(cols, tau, prior, mix, draws=20)
    np.testing.assert_allclose(post.subsets.sum(axis=1), 1.0)
    np.testing.assert_allclose(post.log_evidence, got, atol=1e-9)


def test_subset_force_scale_matches_quadrature(rng):
    """One phalanx of two touching with the scale of its subset, not its own."""
    cols = _synthetic_columns(rng, 1, 3, 2)
    base = _prior(2, {1: 0.5, 3: 0.5}, [0.3], [0.0], scale=0.6)
    sfs = np.array([[0.6, 0.6], [1.5, 0.6], [0.6, 0.6], [0.4, 0.3]])
    prior = replace(base, subset_force_scale=sfs)
    noise = 0.004
    a = 0.7 * cols.Na[0] + 0.3 * cols.Nb[0]  # (3, 2)
    tau = (a[:, 0] * 0.8 + rng.normal(size=3) * noise)[None]

    def like(r):
        return np.exp(-0.5 * r @ r / noise**2) / (2 * math.pi * noise**2) ** 1.5

    def half(x, s):
        return 2 * np.exp(-0.5 * x * x / s**2) / math.sqrt(2 * math.pi * s * s)

    one, _ = integrate.quad(lambda x: like(tau[0] - a[:, 0] * x) * half(x, 1.5), 0, 12)
    two, _ = integrate.dblquad(
        lambda y, x: like(tau[0] - a @ [x, y]) * half(x, 0.4) * half(y, 0.3),
        0, 4, 0, 4, epsabs=0, epsrel=1e-9,
    )  # fmt: skip
    got = log_evidence(cols, tau, prior, TorqueNoise(noise))
    np.testing.assert_allclose(got, [math.log(0.5 * one + 0.5 * two)], rtol=0, atol=1e-5)


def test_noise_and_scales_round_trip_and_refuse_bad_values(tmp_path):
    p = replace(
        ContactPrior.uninformative(3),
        noise_scales=(1.0, 3.0),
        noise_weights=(0.8, 0.2),
        subset_force_scale=np.full((8, 3), 0.7),
    )
    back = ContactPrior.load(p.save(tmp_path / "p.json"))
    assert back.to_dict() == p.to_dict()
    np.testing.assert_allclose(back.scales(np.array([5]), np.array([[0, 2]])), [[0.7, 0.7]])
    with pytest.raises(ParameterError, match="subset_force_scale"):
        replace(p, subset_force_scale=np.ones((4, 3)))
    with pytest.raises(ParameterError, match="noise_weights"):
        replace(p, noise_weights=(0.5, 0.2))
    with pytest.raises(ParameterError, match="weights"):
        TorqueNoise(1e-3, (1.0, 2.0), (1.0,))
    with pytest.raises(ParameterError, match="scales"):
        TorqueNoise(1e-3, (0.0,), (1.0,))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_small_spd_inverse_matches_numpy(k, rng):
    from handmodel.estimation._small_spd import spd_inverse

    B = rng.normal(size=(50, k, k)) * rng.uniform(0.01, 100, size=(50, 1, 1))
    M = B @ np.swapaxes(B, -1, -2) + 1e-3 * np.eye(k)
    inv, logdet = spd_inverse(M)
    np.testing.assert_allclose(inv @ M, np.broadcast_to(np.eye(k), M.shape), atol=1e-7)
    np.testing.assert_allclose(logdet, np.linalg.slogdet(M)[1], rtol=1e-10, atol=1e-9)
