"""The simulated grasp data set and the prior fitted to it."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.relaxed import surface_columns
from handmodel.sim import dataset

pytest.importorskip("mujoco")

P = softhand.DEFAULTS


def test_splits_draw_disjoint_objects():
    lo, hi = dataset.HELD_OUT_RADII
    train = dataset.draw_objects("train", 40, seed=1)
    held = dataset.draw_objects("held_out", 40, seed=1001)
    assert all(not (lo <= o.radius <= hi) for o, _ in train)
    assert all(lo <= o.radius <= hi for o, _ in held)
    # the held-out contact stiffness is neither of the training ones
    assert {o.solref for o, _ in held}.isdisjoint({o.solref for o, _ in train})
    with pytest.raises(hm.ParameterError, match="split"):
        dataset.draw_objects("test", 1, seed=0)


@pytest.fixture(scope="module")
def samples(tmp_path_factory):
    s = dataset.generate("softhand", "train", 2, seed=5)
    path = s.save(tmp_path_factory.mktemp("ds") / "s.npz")
    return dataset.load_samples(path)


def test_samples_explain_their_own_torques(samples):
    """The stored truth (normal and tangential force at position u, in the finger's own
    base frame, with the gravity turned into it) closes the estimator's balance
    ``r f - E - G = sum_j n_j ((1 - u) Na + u Nb) + t_j T`` to the rig's 1 % of |r f|."""
    assert samples.size > 10 and np.any(samples.normal > 0.05)
    fg = samples.finger()
    est = hm.ContactEstimator(fg, P.ligament(), P.r, method="located")
    problem = est.build(samples.q, samples.f, samples.g)
    cols = surface_columns(fg, problem.q, est.surfaces, problem.A)
    u = np.nan_to_num(samples.location)
    n, t = samples.normal, samples.tangential
    on = n > 0.05
    n, t = np.where(on, n, 0.0), np.where(on, t, 0.0)
    model = (
        np.einsum("sik,sk->si", cols.Na, n * (1 - u))
        + np.einsum("sik,sk->si", cols.Nb, n * u)
        + np.einsum("sik,sk->si", cols.T, t)
    )
    scale = np.linalg.norm(np.asarray(P.r)) * samples.f
    err = np.linalg.norm(model - problem.tau, axis=1) / scale
    assert np.all(err < 0.02), err.max()
    # the vectors are the same forces, in the finger's base frame
    np.testing.assert_allclose(
        np.einsum("skc,skc->sk", samples.vectors, cols.normals), samples.normal, atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.norm(samples.g, axis=1), 9.81)


def test_fitted_prior_matches_the_sample_frequencies(samples):
    from handmodel.sim.fit_prior import fit_prior

    prior = fit_prior(samples, calibration_size=20, noise_grid=[1e-3, 3e-3])
    on = samples.normal > 0.05
    masks = (on * (1 << np.arange(3))).sum(axis=1)
    counts = np.bincount(masks, minlength=8) + 0.5
    np.testing.assert_allclose(prior.subsets, counts / counts.sum())
    for j in range(3):
        if on[:, j].any():
            want = np.sqrt(np.mean(samples.normal[on[:, j], j] ** 2))
            np.testing.assert_allclose(prior.force_scale[j], want)
    assert prior.noise_std in (1e-3, 3e-3)
    assert prior.lengths == tuple(samples.finger().phalanx_lengths)


def test_validation_split_holds_out_whole_runs(samples):
    from handmodel.sim.fit_prior import validation_split

    fit, val = validation_split(samples, 0.2)
    assert fit.size + val.size == samples.size and fit.size and val.size
    assert set(np.unique(fit.run)).isdisjoint(np.unique(val.run))
    assert val.split == "train/validation"
    with pytest.raises(hm.ParameterError, match="fraction"):
        validation_split(samples, 1.5)
    one = validation_split(samples)[1]
    with pytest.raises(hm.ParameterError, match="at least 2 runs"):
        validation_split(one)


def test_candidates_sit_on_the_clusters_of_the_contacts():
    """Ratios clustered at the cone edges +/- mu and at 0: the k-means centres are the
    clusters' means and the weights their shares (plus the pseudo count)."""
    from handmodel.sim.fit_prior import _centres

    rng = np.random.default_rng(0)
    v = np.concatenate(
        [
            -0.8 + 0.01 * rng.standard_normal(60),
            0.01 * rng.standard_normal(20),
            0.6 + 0.01 * rng.standard_normal(20),
        ]
    )
    points, w = _centres(v, 0.0, 3, 0.0)
    np.testing.assert_allclose(points, [v[:60].mean(), 0.0, v[80:].mean()])
    np.testing.assert_allclose(w, [0.6, 0.2, 0.2])
    points, w = _centres(v, 0.0, 1, 0.5)
    np.testing.assert_allclose(points, [0.0])
    np.testing.assert_allclose(w, [1.0])
