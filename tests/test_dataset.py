"""The simulated grasp data set and the prior fitted to it."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.estimation.relaxed import surface_columns
from handmodel.sim import dataset

pytest.importorskip("mujoco")


@pytest.mark.parametrize("design", list(dataset.DESIGNS))
def test_splits_draw_disjoint_objects(design):
    """Every shape in both splits; the held-out sizes (half widths along x, times the
    design's scale) inside the band the training never draws; fingers clear of every
    object by the clearance when extended; the held-out contact stiffness unseen."""
    k = dataset.DESIGNS[design].scale
    lo, hi = (k * v for v in dataset.HELD_OUT_SIZES)
    train = dataset.draw_objects("train", 60, seed=1, design=design)
    held = dataset.draw_objects("held_out", 60, seed=1001, design=design)
    for objs in (train, held):
        assert {o.shape for o, _ in objs} == set(dataset.SHAPE_SHARES)
    w = lambda o: o.extent((1.0, 0.0))  # noqa: E731
    assert all(not (lo - 1e-12 <= w(o) <= hi + 1e-12) for o, _ in train)
    assert all(lo - 1e-12 <= w(o) <= hi + 1e-12 for o, _ in held)
    thickness = dataset.DESIGNS[design].thickness
    for o, f in train + held:
        # the extended palmar faces at x = +-(spacing - thickness) / 2
        face = (o.spacing - thickness) / 2
        assert face - (abs(o.center[0]) + w(o)) == pytest.approx(0.0005, abs=1e-9)
        assert dataset.DESIGNS[design].forces[0] <= f <= dataset.DESIGNS[design].forces[1]
    assert {o.solref for o, _ in held}.isdisjoint({o.solref for o, _ in train})
    with pytest.raises(hm.ParameterError, match="split"):
        dataset.draw_objects("test", 1, seed=0)
    with pytest.raises(hm.ParameterError, match="choose one of"):
        dataset.draw_objects("train", 1, seed=0, design="barrett")


@pytest.fixture(scope="module", params=["softhand", "openhand"])
def samples(request, tmp_path_factory):
    s = dataset.generate(request.param, "train", 3, seed=5)
    path = s.save(tmp_path_factory.mktemp("ds") / "s.npz")
    return dataset.load_samples(path)


def test_samples_explain_their_own_torques(samples):
    """The stored truth (normal and tangential force at position u, in the finger's own
    base frame, with the gravity turned into it) closes the estimator's balance
    ``r f - E - G = sum_j n_j ((1 - u) Na + u Nb) + t_j T`` to the rig's 1 % of |r f|
    (plus what contacts under the 0.05 N threshold may add), with the design's own field
    and moment arms."""
    assert samples.size > 10 and np.any(samples.normal > 0.05)
    fg = samples.finger()
    P = samples.parameters()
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
    # contacts under 0.05 N carry no stored position and are left out of the model: the
    # balance may miss their torque, at most |n| max(|Na|, |Nb|) + |t| |T| each
    off = ~on
    arm = np.maximum(np.linalg.norm(cols.Na, axis=1), np.linalg.norm(cols.Nb, axis=1))
    missed = np.abs(samples.normal) * arm + np.abs(samples.tangential) * np.linalg.norm(
        cols.T, axis=1
    )
    bound = 0.02 + (off * missed).sum(axis=1) / scale
    # a contact beyond an end of the palmar segment (on the rolling joint's part of the
    # phalanx box) is stored clipped to u = 0 or 1: its torque is not the stored one's
    clipped = np.any((samples.location == 0) | (samples.location == 1), axis=1)
    assert clipped.mean() < 0.25
    assert np.all(err[~clipped] < bound[~clipped]), (err - bound)[~clipped].max()
    assert np.median(err) < 0.01
    # the vectors are the same forces, in the finger's base frame
    np.testing.assert_allclose(
        np.einsum("skc,skc->sk", samples.vectors, cols.normals), samples.normal, atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.norm(samples.g, axis=1), 9.81)
    assert set(np.unique(samples.shape)) <= set(dataset.SHAPE_SHARES)
    assert len(samples.shape) == samples.size


def test_files_without_shapes_read_as_cylinders(samples, tmp_path):
    """A data set written before boxes and spheres (no ``shape`` array) still loads."""
    import io

    buf = io.BytesIO()
    keep = [k for k in dataset._ARRAYS if k != "shape"]
    np.savez(
        buf, design=samples.design, split=samples.split, **{k: getattr(samples, k) for k in keep}
    )
    path = tmp_path / "old.npz"
    path.write_bytes(buf.getvalue())
    old = dataset.load_samples(path)
    assert old.size == samples.size and set(old.shape) == {"cylinder"}


def test_fitted_prior_matches_the_sample_frequencies(samples):
    from handmodel.sim.fit_prior import fit_prior

    prior = fit_prior(samples, calibration_size=20, noise_grid=[1e-3, 3e-3])
    on = samples.normal > 0.05
    m = on.shape[1]
    masks = (on * (1 << np.arange(m))).sum(axis=1)
    counts = np.bincount(masks, minlength=2**m) + 0.5
    np.testing.assert_allclose(prior.subsets, counts / counts.sum())
    for j in range(m):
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
