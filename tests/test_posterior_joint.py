"""Joint candidates per touching subset (``ContactPrior.joint``) against independent
references: numerical integration of the marginal likelihood, the per-phalanx grids
they generalise, and a fit that recovers the prior synthetic samples were drawn from."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import integrate
from test_posterior import _prior, _synthetic_columns

from handmodel.estimation.posterior import TorqueNoise, contact_posterior, log_evidence
from handmodel.estimation.prior import ContactPrior, SubsetCandidates
from handmodel.exceptions import ParameterError
from handmodel.sim._clusters import kmeans_fixed


def test_joint_candidates_match_quadrature(rng):
    """Two touching phalanges, two joint candidates of their own positions, ratios and
    force scales, and one phalanx alone on the grid: the evidence is the weighted sum
    of three integrals over the forces."""
    cols = _synthetic_columns(rng, 1, 3, 2)
    base = _prior(2, {1: 0.4, 3: 0.6}, [0.3], [0.0], scale=0.6)
    joint = SubsetCandidates(
        3, [[0.2, 0.9], [0.7, 0.4]], [[-0.5, 0.3], [0.1, -0.8]], [0.25, 0.75],
        [[0.5, 0.9], [1.2, 0.3]],
    )  # fmt: skip
    prior = replace(base, joint=(joint,))
    noise = 0.004

    def col(j, u, g):
        return (1 - u) * cols.Na[0, :, j] + u * cols.Nb[0, :, j] + g * cols.T[0, :, j]

    A = np.stack([col(0, 0.7, 0.1), col(1, 0.4, -0.8)], axis=1)
    tau = (A @ [0.9, 0.2] + rng.normal(size=3) * noise)[None]

    def like(r):
        return np.exp(-0.5 * r @ r / noise**2) / (2 * math.pi * noise**2) ** 1.5

    def half(x, s):
        return 2 * np.exp(-0.5 * x * x / s**2) / math.sqrt(2 * math.pi * s * s)

    a1 = col(0, 0.3, 0.0)
    one, _ = integrate.quad(lambda x: like(tau[0] - a1 * x) * half(x, 0.6), 0, 6, limit=200)
    two = 0.0
    for c in range(2):
        Ac = np.stack(
            [col(j, *joint.locations[c, j : j + 1], joint.ratios[c, j]) for j in (0, 1)], 1
        )
        s = joint.force_scale[c]
        val, _ = integrate.dblquad(
            lambda y, x, Ac=Ac, s=s: like(tau[0] - Ac @ [x, y]) * half(x, s[0]) * half(y, s[1]),
            0, 6, 0, 6, epsabs=0, epsrel=1e-9,
        )  # fmt: skip
        two += joint.weights[c] * val
    got = log_evidence(cols, tau, prior, TorqueNoise(noise))
    np.testing.assert_allclose(got, [math.log(0.4 * one + 0.6 * two)], rtol=0, atol=1e-5)


def test_joint_candidates_listing_the_grid_give_the_grid_posterior(rng):
    """The product of per-phalanx grids written out as joint candidates of every subset
    is the same prior: the same evidence, probabilities and (same draws) forces."""
    m = 3
    cols = _synthetic_columns(rng, 8, 3, m)
    grid = ContactPrior.uninformative(m, force_scale=0.5, noise_std=2e-3, locations=2, ratios=2)
    joint = []
    for mask in range(1, 2**m):
        members = [j for j in range(m) if mask >> j & 1]
        loc, rat, w = [], [], []
        for choice in np.ndindex(*([4] * len(members))):
            loc.append([grid.locations[j, c // 2] for j, c in zip(members, choice)])
            rat.append([grid.ratios[j, c % 2] for j, c in zip(members, choice)])
            w.append(
                np.prod(
                    [
                        grid.location_weights[j, c // 2] * grid.ratio_weights[j, c % 2]
                        for j, c in zip(members, choice)
                    ]
                )
            )
        scale = np.full((len(w), len(members)), 0.5)
        joint.append(SubsetCandidates(mask, loc, rat, np.array(w) / np.sum(w), scale))
    listed = replace(grid, joint=tuple(joint))
    tau = np.einsum("sik,sk->si", cols.Na + cols.Nb, rng.uniform(0, 0.6, (8, m)))
    noise = TorqueNoise(2e-3)
    a = contact_posterior(cols, tau, grid, noise, draws=50)
    b = contact_posterior(cols, tau, listed, noise, draws=50)
    np.testing.assert_allclose(b.log_evidence, a.log_evidence, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.subsets, a.subsets, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.probability, a.probability, rtol=0, atol=1e-10)


def _synthetic_samples(rng, N=3000):
    """Grasp samples drawn from a known joint prior of the SoftHand finger: subset
    {1, 2} only, two well separated candidates with their own force scales."""
    from handmodel.sim.dataset import GraspSamples

    centres = np.array([[[0.2, -0.8], [0.7, -0.6]], [[0.8, 0.5], [0.1, 0.9]]])  # (c, k, 2)
    scales = np.array([[0.4, 1.5], [2.0, 0.7]])
    share = np.array([0.7, 0.3])
    c = rng.choice(2, size=N, p=share)
    normal = np.zeros((N, 3))
    normal[:, 1:] = np.abs(rng.normal(size=(N, 2))) * scales[c] + 0.06
    loc = np.full((N, 3), np.nan)
    loc[:, 1:] = centres[c, :, 0] + 0.01 * rng.standard_normal((N, 2))
    ratio = centres[c, :, 1] + 0.01 * rng.standard_normal((N, 2))
    tang = np.zeros((N, 3))
    tang[:, 1:] = ratio * normal[:, 1:]
    z = np.zeros((N, 3))
    samples = GraspSamples(
        "softhand", "train", z, np.full(N, 5.0), z, normal, tang, loc,
        np.zeros((N, 3, 3)), np.full(N, 1.0), np.zeros(N, bool), np.arange(N) % 10,
    )  # fmt: skip
    return samples, centres, scales, share, c


def test_fit_recovers_the_joint_prior_samples_were_drawn_from(rng):
    from handmodel.sim.fit_prior import fit_structure

    samples, centres, scales, share, c = _synthetic_samples(rng)
    assert np.allclose(np.bincount(c) / len(c), share, atol=0.03)
    prior = fit_structure(samples, joint=3, pseudo_count=1e-9)
    (cand,) = prior.joint
    assert cand.mask == 6
    assert len(cand.weights) == 3
    # the fixed centre (u*, 0) gets no samples; the free ones are the two clusters
    order = np.argsort(-cand.weights)
    np.testing.assert_allclose(cand.weights[order], [0.7, 0.3, 0.0], atol=0.03)
    for i, got in enumerate(order[:2]):
        np.testing.assert_allclose(cand.locations[got], centres[i, :, 0], atol=5e-3)
        np.testing.assert_allclose(cand.ratios[got], centres[i, :, 1], atol=5e-3)
        mine = c == i
        want = np.sqrt(np.mean(samples.normal[mine][:, 1:] ** 2, axis=0))
        np.testing.assert_allclose(cand.force_scale[got], want, rtol=1e-9)
        # E[(s |Z| + 0.06)^2] of the forces drawn: the half-normal scale, shifted
        s = scales[i]
        rms = np.sqrt(s**2 + 2 * 0.06 * s * math.sqrt(2 / math.pi) + 0.06**2)
        np.testing.assert_allclose(cand.force_scale[got], rms, rtol=0.05)


def test_kmeans_keeps_its_fixed_centre_and_finds_the_clusters(rng):
    pts = np.concatenate([rng.normal(3, 0.01, (50, 2)), rng.normal(-2, 0.01, (30, 2))])
    centres, labels = kmeans_fixed(pts, np.zeros(2), 3)
    np.testing.assert_array_equal(centres[0], [0.0, 0.0])
    got = sorted(centres[1:].tolist())
    np.testing.assert_allclose(got, [pts[50:].mean(0), pts[:50].mean(0)], atol=1e-12)
    assert np.bincount(labels, minlength=3)[0] == 0
    centres, labels = kmeans_fixed(pts[:1], np.zeros(2), 5)
    assert len(centres) == 2 and labels.tolist() == [1]


def test_joint_prior_round_trips_and_refuses_bad_values(tmp_path):
    base = ContactPrior.uninformative(3)
    cand = SubsetCandidates(5, [[0.1, 0.9]], [[0.0, -0.5]], [1.0], [[1.0, 2.0]])
    p = replace(base, joint=(cand,))
    path = p.save(tmp_path / "p.json")
    assert json.loads(path.read_text())["format"] == "handmodel.auto_prior/2"
    back = ContactPrior.load(path)
    assert back.to_dict() == p.to_dict()
    old = base.to_dict()
    assert old["format"] == "handmodel.auto_prior/1" and "joint" not in old
    assert ContactPrior.from_dict(old).joint is None  # the first format still reads
    with pytest.raises(ParameterError, match="newer handmodel"):
        ContactPrior.from_dict({**old, "format": "handmodel.auto_prior/9"})
    with pytest.raises(ParameterError, match="1 to 3 bits"):
        SubsetCandidates(15, [[0.1] * 4], [[0.0] * 4], [1.0], [[1.0] * 4])
    with pytest.raises(ParameterError, match="locations"):
        SubsetCandidates(5, [[0.1]], [[0.0]], [1.0], [[1.0]])
    with pytest.raises(ParameterError, match="sum to 1"):
        SubsetCandidates(1, [[0.1]], [[0.0]], [0.5], [[1.0]])
    with pytest.raises(ParameterError, match="force_scale"):
        SubsetCandidates(1, [[0.1]], [[0.0]], [1.0], [[0.0]])
    with pytest.raises(ParameterError, match="one entry per subset"):
        replace(base, joint=(cand, cand))
    with pytest.raises(ParameterError, match="one entry per subset"):
        replace(base, joint=(SubsetCandidates(8, [[0.1]], [[0.0]], [1.0], [[1.0]]),))
    with pytest.raises(ParameterError, match="tuple of SubsetCandidates"):
        replace(base, joint=(cand.to_dict(),))
