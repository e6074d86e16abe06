"""Priors by posture (``ContactPrior.bins``) and the point estimate of least expected
relative error, against independent references: each bin's prior run on its samples
alone, a brute-force nearest centre, a general-purpose minimiser of the relative error."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from _relaxed_cases import torques
from scipy.optimize import minimize
from test_posterior import EVERYWHERE, _columns, _prior
from test_posterior_joint import _synthetic_samples

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation._point import RELATIVE_FLOOR, point_estimate
from handmodel.estimation.posterior import TorqueNoise, contact_posterior
from handmodel.estimation.prior import ContactPrior, bundled_prior
from handmodel.estimation.prior_bins import PostureBins, binned_posterior
from handmodel.exceptions import ParameterError

P = softhand.DEFAULTS


def _relative_cost(y, x):
    """The mean relative error of ``y`` over the draws ``x`` (S, K) above the floor."""
    size = np.linalg.norm(x, axis=1)
    keep = size > RELATIVE_FLOOR
    return float(np.mean(np.linalg.norm(x[keep] - y, axis=1) / size[keep]))


def test_relative_point_minimises_the_expected_relative_error(rng):
    """Two modes of different sizes: the relative point is the minimiser of the mean
    relative error over the draws (Nelder-Mead on the definition), and it sits nearer
    the smaller mode than the geometric median does."""
    N, S, m = 3, 300, 2
    small = rng.random((N, S, 1)) < 0.45
    n = np.where(small, 0.5, 3.0) + 0.05 * rng.standard_normal((N, S, m))
    t = np.where(small, 0.2, -0.9) * n + 0.02 * rng.standard_normal((N, S, m))
    n[:, :5] = 0.0  # draws without contact: below the floor, no weight
    t[:, :5] = 0.0
    rn, rt = point_estimate(n, t, "relative")
    gn, gt = point_estimate(n, t, "geomedian")
    for i in range(N):
        x = np.concatenate([n[i], t[i]], axis=1)
        ref = minimize(_relative_cost, x[-1], args=(x,), method="Nelder-Mead",
                       options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 40000,
                                "maxfev": 40000}).x  # fmt: skip
        got = np.concatenate([rn[i], rt[i]])
        assert _relative_cost(got, x) <= _relative_cost(ref, x) * (1 + 1e-6)
        np.testing.assert_allclose(got, ref, atol=2e-3)
        geo = np.concatenate([gn[i], gt[i]])
        assert _relative_cost(got, x) < _relative_cost(geo, x) - 1e-3


def test_relative_point_below_the_floor_is_the_geometric_median(rng):
    n = 0.01 * rng.random((2, 50, 3))
    t = 0.005 * rng.standard_normal((2, 50, 3))
    for a, b in zip(point_estimate(n, t, "relative"), point_estimate(n, t, "geomedian")):
        np.testing.assert_array_equal(a, b)


def test_relative_point_recovers_the_truth_when_it_is_a_candidate(softhand_finger):
    fg = softhand_finger
    q = np.array([0.3, 0.4, 0.5])
    normal, tangential, u = [0.0, 0.4, 0.3], [0.0, 0.08, -0.06], [0.5, 0.8, 0.8]
    tau, _ = torques(fg, q, np.array(normal), np.array(tangential), np.array(u))
    cols, _ = _columns(fg, q[None])
    prior = _prior(3, {mask: 1.0 for mask in range(8)}, *EVERYWHERE, scale=0.5)
    post = contact_posterior(cols, tau[None], prior, TorqueNoise(1e-9), draws=50, point="relative")
    np.testing.assert_allclose(post.forces[0], normal, atol=1e-6)
    np.testing.assert_allclose(post.tangential[0], tangential, atol=1e-6)


def _bins() -> tuple[PostureBins, tuple[ContactPrior, ...]]:
    """Three bins with priors that differ (which phalanges touch, how hard)."""
    base = ContactPrior.uninformative(3, force_scale=1.0, noise_std=2e-3)
    one = np.zeros(8)
    one[[1, 2, 4]] = 1 / 3
    priors = (
        replace(base, force_scale=np.array([0.5, 0.5, 0.5])),
        replace(base, subsets=one),
        replace(base, force_scale=np.array([2.0, 1.0, 0.3])),
    )
    centres = np.array([[0.0, 0.0, 0.0], [1.5, 1.0, 0.5], [-1.0, -1.0, -1.5]])
    return PostureBins(
        centres, np.array([0.5, 0.6, 0.6]), np.array([0.2, 0.25, 0.3]), priors
    ), priors


def test_bins_assign_the_nearest_centre_in_the_standardised_posture(rng):
    bins, _ = _bins()
    q = rng.uniform(0.0, 1.2, (200, 3))
    z = (q - bins.mean) / bins.scale
    brute = [int(np.argmin([np.sum((zi - c) ** 2) for c in bins.centres])) for zi in z]
    np.testing.assert_array_equal(bins.assign(q), brute)
    assert len(set(brute)) == 3  # every bin in use
    with pytest.raises(ParameterError, match="3 coordinates"):
        bins.assign(np.zeros((2, 2)))


@pytest.mark.parametrize("solver", ["reference", "compiled"])
def test_binned_posterior_is_each_bins_prior_on_its_samples(softhand_finger, rng, solver):
    """The estimator with a binned prior gives every sample what its bin's prior gives
    it alone (probabilities, evidence, forces, intervals), and differs from the prior
    without bins."""
    if solver == "compiled":
        pytest.importorskip("numba")
    bins, priors = _bins()
    pooled = ContactPrior.uninformative(3, force_scale=1.0, noise_std=2e-3)
    binned = replace(pooled, bins=bins)
    q = rng.uniform(0.0, 1.2, (24, 3))
    f = rng.uniform(2.0, 9.0, 24)
    labels = bins.assign(q)

    def est(prior):
        return hm.ContactEstimator(
            softhand_finger, P.ligament(), P.r, method="auto", prior=prior, solver=solver,
            point="geomedian", draws=60,
        )  # fmt: skip

    got = est(binned).estimate(q, f)
    for b in range(3):
        idx = np.flatnonzero(labels == b)
        want = est(priors[b]).estimate(q[idx], f[idx])
        np.testing.assert_allclose(got.forces[idx], want.forces, rtol=0, atol=1e-12)
        for name in ("probability", "interval", "log_evidence", "subsets", "tangential"):
            np.testing.assert_allclose(
                getattr(got.details, name)[idx], getattr(want.details, name), rtol=0, atol=1e-12
            )
    plain = est(pooled).estimate(q, f)
    assert np.abs(plain.details.log_evidence - got.details.log_evidence).max() > 1e-3


def test_binned_posterior_without_bins_is_the_solver(softhand_finger, rng):
    q = rng.uniform(0.2, 0.8, (5, 3))
    cols, tau = _columns(softhand_finger, q)
    tau = rng.normal(scale=2e-3, size=(5, 3))
    prior = ContactPrior.uninformative(3, noise_std=2e-3)
    a = binned_posterior(contact_posterior, cols, tau, q, prior, TorqueNoise(2e-3), draws=20)
    b = contact_posterior(cols, tau, prior, TorqueNoise(2e-3), draws=20)
    np.testing.assert_array_equal(a.forces, b.forces)
    np.testing.assert_array_equal(a.log_evidence, b.log_evidence)


def test_the_stream_uses_each_samples_bin(softhand_finger, rng):
    pytest.importorskip("numba")
    from handmodel.estimation.auto_stream import AutoStreamingEstimator

    bins, _ = _bins()
    prior = replace(ContactPrior.uninformative(3, noise_std=2e-3), bins=bins)
    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="auto", prior=prior)
    q = rng.uniform(0.0, 1.2, (12, 3))
    f = rng.uniform(2.0, 10.0, 12)
    assert len(set(bins.assign(q))) > 1
    batch = est.estimate(q, f)
    stream = AutoStreamingEstimator(est)
    for s in range(12):
        stream.update(q[s], f[s])
        np.testing.assert_allclose(stream.subsets, batch.details.subsets[s], rtol=0, atol=1e-9)
        assert abs(stream.log_evidence - batch.details.log_evidence[s]) < 1e-9


def test_binned_prior_round_trips_and_old_formats_load(tmp_path):
    bins, priors = _bins()
    prior = replace(ContactPrior.uninformative(3, noise_std=2e-3), bins=bins, point="relative")
    path = prior.save(tmp_path / "binned.json")
    data = json.loads(path.read_text())
    assert data["format"] == "handmodel.auto_prior/3"
    back = ContactPrior.load(path)
    assert back.point == "relative"
    np.testing.assert_array_equal(back.bins.centres, bins.centres)
    np.testing.assert_array_equal(back.bins.mean, bins.mean)
    np.testing.assert_array_equal(back.bins.scale, bins.scale)
    for a, b in zip(back.bins.priors, priors):
        np.testing.assert_array_equal(a.subsets, b.subsets)
        np.testing.assert_array_equal(a.force_scale, b.force_scale)
    # the earlier formats: /1 (no joint candidates) and the shipped /2
    plain = ContactPrior.uninformative(3).to_dict()
    assert plain["format"] == "handmodel.auto_prior/1"
    assert ContactPrior.from_dict(plain).bins is None
    assert bundled_prior("softhand").bins is None
    # malformed bins name what is wrong
    bad = dict(data, bins=dict(data["bins"], centres=[[0.0, 0.0, 0.0]]))
    with pytest.raises(ParameterError, match="3 ContactPriors|1 ContactPriors"):
        ContactPrior.from_dict(bad, where="x.json")
    missing = dict(data, bins={k: v for k, v in data["bins"].items() if k != "scale_rad"})
    with pytest.raises(ParameterError, match="scale_rad"):
        ContactPrior.from_dict(missing, where="x.json")


def test_bins_refuse_bad_values():
    bins, priors = _bins()
    with pytest.raises(ParameterError, match="scale"):
        PostureBins(bins.centres, bins.mean, np.array([0.2, 0.0, 0.3]), priors)
    with pytest.raises(ParameterError, match="mean"):
        PostureBins(bins.centres, np.zeros(2), bins.scale, priors)
    with pytest.raises(ParameterError, match="ContactPriors"):
        PostureBins(bins.centres, bins.mean, bins.scale, priors[:2])
    nested = replace(priors[0], bins=bins)
    with pytest.raises(ParameterError, match="bins of their own"):
        PostureBins(bins.centres, bins.mean, bins.scale, (nested, *priors[1:]))
    two = ContactPrior.uninformative(2)
    with pytest.raises(ParameterError, match="3 phalanges"):
        replace(two, bins=bins)


def test_fit_binned_fits_each_bin_on_its_own_samples(rng):
    """Two clusters of postures with different touching subsets: the bins recover the
    clusters and each bin's subset frequencies are its own samples'."""
    from handmodel.sim.fit_prior import fit_binned, fit_structure

    samples, *_ = _synthetic_samples(rng, N=800)
    close = rng.random(samples.size) < 0.5
    q = np.where(close[:, None], [1.0, 1.0, 1.0], [0.2, 0.2, 0.2])
    q = q + 0.01 * rng.standard_normal(q.shape)
    normal = samples.normal.copy()
    normal[close, 1] = 0.0  # closed postures: the distal phalanx alone
    samples = replace(samples, q=q, normal=normal)
    assert fit_binned(samples, 1, joint=0).bins is None
    prior = fit_binned(samples, 3, joint=0, pseudo_count=1e-9)
    labels = prior.bins.assign(q)
    for b, p in enumerate(prior.bins.priors):
        mine = labels == b
        if not mine.any():
            continue
        want = fit_structure(replace(samples, **_rows(samples, mine)), joint=0, pseudo_count=1e-9)
        np.testing.assert_allclose(p.subsets, want.subsets, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.force_scale, want.force_scale, rtol=1e-12)
    # the closed postures' bins know the distal phalanx touches alone
    closed = prior.bins.priors[int(prior.bins.assign(np.array([[1.0, 1.0, 1.0]]))[0])]
    assert closed.subsets[4] > 0.99
    with pytest.raises(ParameterError, match="bins"):
        fit_binned(samples, 0)


def _rows(samples, keep):
    from handmodel.sim.dataset import _ARRAYS

    return {k: getattr(samples, k)[keep] for k in _ARRAYS}


def test_radius_split_holds_out_the_runs_of_the_bands(rng):
    """The validation runs are those whose redrawn object's radius is in a band."""
    pytest.importorskip("mujoco")
    from handmodel.sim.dataset import SEEDS, draw_objects
    from handmodel.sim.fit_prior import radius_split

    samples, *_ = _synthetic_samples(rng, N=300)
    samples = replace(samples, run=np.arange(samples.size) % 40)
    drawn = draw_objects("train", 40, SEEDS["train"], samples.design)
    radii = np.array([o.extent((1.0, 0.0)) for o, _ in drawn])
    bands = ((0.012, 0.016), (0.028, 0.031))
    fit, val = radius_split(samples, bands)
    inside = {i for i, r in enumerate(radii) if any(lo <= r < hi for lo, hi in bands)}
    assert 0 < len(inside) < 40
    assert set(np.unique(val.run)) == inside
    assert set(np.unique(fit.run)).isdisjoint(inside)
    assert fit.size + val.size == samples.size
    with pytest.raises(ParameterError, match="bands"):
        radius_split(samples, ((0.5, 0.6),))
