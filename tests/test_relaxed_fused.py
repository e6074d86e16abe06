"""The relaxed estimators' problem built in compiled code (``relaxed_fused``) equals the
NumPy-built one, and the one-call streaming step equals the batch estimate."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand

pytest.importorskip("numba")

from test_fused import FINGERS
from test_planar_batch import _postures, _random_fingers

from handmodel.estimation.relaxed_fused import PreparedProblem, fused_relaxed
from handmodel.estimation.relaxed_stream import RelaxedStreamingEstimator

P = softhand.DEFAULTS
TOL = 1e-10
METHODS = (
    ("friction_cone", {"friction": 0.5}),
    ("located", {"friction": 0.5}),
    ("located", {}),
)
CASES = [(name, f) for name, f in FINGERS + _random_fingers() if f.m <= 3]
FIELDS = (
    "forces", "raw", "tau", "residual", "condition", "points", "directions", "force_range",
    "reaction",
)  # fmt: skip
FLAGS = ("valid", "ill_conditioned", "out_of_limits", "clipped", "at_limit", "determined")


def _field(finger):
    """The SoftHand ligament on three coordinates, a linear spring on others."""
    if finger.n == 3:
        return P.ligament()
    n = finger.n
    return hm.LinearSpring(np.linspace(0.02, 0.08, n), np.linspace(-0.1, 0.2, n))


def _numpy_built(est, q, f, g):
    """The estimate with the problem built by NumPy (the reference of the fused build)."""
    return est.solve(est.build(q, f, g))


def _same(a, b, label: str, rtol: float = 1e-10) -> None:
    for name in FIELDS:
        x, y = np.asarray(getattr(a, name), float), np.asarray(getattr(b, name), float)
        np.testing.assert_allclose(x, y, atol=TOL, rtol=rtol, err_msg=f"{label}: {name}")
    for name in FLAGS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("tangential", "location", "tangents"):
        x, y = getattr(a.details, name), getattr(b.details, name)
        np.testing.assert_allclose(x, y, atol=TOL, rtol=rtol, err_msg=f"{label}: {name}")
    if a.details.levels is not None:
        # a different model only on a tie (equal penalty and residual), same forces
        assert np.mean(np.all(a.details.levels == b.details.levels, axis=-1)) >= 0.8


@pytest.mark.parametrize(("name", "finger"), CASES, ids=[n for n, _ in CASES])
def test_fused_build_equals_the_numpy_build(name, finger, rng):
    q = _postures(finger, rng, 10)  # beyond the limits and on the stops too
    q[:3] = np.clip(q[:3], finger.lower, finger.upper)  # exactly on a stop
    r = np.full(finger.n, 0.008)
    g_each = rng.normal(size=(len(q), 3)) * 9.81
    # arbitrary contact directions: forces of 150 N whose second stage (and contact
    # point) moves by up to 1e-7 of them when its inputs move by round-off (the same
    # solver on both sides; the problems themselves agree to 1e-12, tested below)
    rtol = 1e-6 if "contacts" in name else 1e-10
    for method, kw in METHODS:
        est = hm.ContactEstimator(finger, _field(finger), r, method=method, **kw)
        fused = fused_relaxed(est)
        square = finger.n == finger.m
        if fused is None:
            assert not square or finger.backend.__class__.__name__ != "PlanarChain"
            continue
        for g in (None, (0.0, 0.0, -9.81), g_each):
            if not fused.group.supports(None if g is None else np.zeros((1, 3))):
                continue
            label = f"{name} {method} {kw} g={'each' if g is g_each else g}"
            gs = None if g is None else np.asarray(g, float)
            prepared = fused.problem(est, q, np.full(len(q), 6.0), gs)
            built = est.build(q, 6.0, g)
            for field in ("A", "tau", "gravity", "points", "directions"):
                np.testing.assert_allclose(
                    getattr(prepared, field), getattr(built, field), atol=1e-12, err_msg=label
                )
            _same(est.estimate(q, 6.0, g), _numpy_built(est, q, 6.0, g), label, rtol)


def test_softhand_runs_the_fused_build_and_one_sample_unbatched(rng):
    finger = softhand.finger()
    est = hm.ContactEstimator(finger, P.ligament(), P.r, method="located", friction=0.5)
    fused = fused_relaxed(est)
    assert fused is not None
    q = rng.uniform(0.05, 0.7, (5, 3))
    problem = fused.problem(est, q, np.full(5, 8.0), np.array([0.0, 0.0, -9.81]))
    assert isinstance(problem, PreparedProblem) and problem.prepared_columns() is not None
    built = est.build(q, 8.0, (0.0, 0.0, -9.81))
    for name in ("A", "tau", "elastic", "gravity", "points", "directions", "condition"):
        np.testing.assert_allclose(getattr(problem, name), getattr(built, name), atol=1e-12)
    np.testing.assert_array_equal(problem.within_limits, built.within_limits)
    one = est.estimate(q[0], 8.0, (0.0, 0.0, -9.81))
    assert one.forces.shape == (3,)
    np.testing.assert_allclose(one.forces, est.estimate(q, 8.0, (0, 0, -9.81)).forces[0])
    # a problem whose postures were replaced computes its columns again
    import dataclasses

    moved = dataclasses.replace(problem, q=q + 0.1)
    assert moved.prepared_columns() is None
    # the reference solver, and an overflowing posture, take the NumPy build
    ref = hm.ContactEstimator(finger, P.ligament(), P.r, method="located", solver="reference")
    assert fused_relaxed(ref) is None
    far = q.copy()
    far[0, 0] = 1e7  # beyond MAX_ANGLE: the NumPy path decides
    assert fused.problem(est, far, np.full(5, 8.0), None) is None
    _same(est.estimate(far, 8.0), _numpy_built(est, far, 8.0, None), "far")


@pytest.mark.parametrize(
    ("name", "finger"),
    [("softhand", softhand.finger()), _random_fingers()[0]],
)
def test_one_call_stream_step_equals_the_batch(name, finger, rng):
    q = _postures(finger, rng, 40)
    r = np.full(finger.n, 0.008)
    g_each = rng.normal(size=(len(q), 3)) * 9.81
    for method, kw in METHODS:
        est = hm.ContactEstimator(finger, _field(finger), r, method=method, **kw)
        stream = RelaxedStreamingEstimator(est)
        assert stream._fast is not None
        for g in (None, g_each):
            batch = est.estimate(q, 6.0, g)
            for s in range(len(q)):
                gs = None if g is None else g[s]
                forces = stream.update(q[s], 6.0, gs)
                np.testing.assert_allclose(forces, batch.forces[s], atol=1e-12)
                np.testing.assert_allclose(stream.tau, batch.tau[s], atol=1e-12)
                np.testing.assert_allclose(stream.residual, batch.residual[s], atol=1e-12)
                np.testing.assert_allclose(
                    stream.tangential, batch.details.tangential[s], atol=1e-12
                )
                np.testing.assert_array_equal(
                    np.isnan(stream.location), np.isnan(batch.details.location[s])
                )


def test_stream_step_checks_its_input():
    finger = softhand.finger()
    est = hm.ContactEstimator(finger, P.ligament(), P.r, method="located", friction=0.5)
    stream = RelaxedStreamingEstimator(est)
    q = np.array([0.2, 0.3, 0.4])
    ok = stream.update(q, 8.0, (0, 0, -9.81)).copy()
    with pytest.raises(hm.InputError, match="q"):
        stream.update(np.array([0.2, np.nan, 0.4]), 8.0)
    with pytest.raises(hm.InputError):
        stream.update(q, float("inf"))
    with pytest.raises(hm.InputError, match="negative"):  # a tendon cannot push
        stream.update(q, -1.0, (0, 0, -9.81))
    with pytest.raises(hm.InputError, match="negative"):
        stream.update(q, -1.0)
    with pytest.raises(hm.InputError):
        stream.update(q, 8.0, (0.0, np.nan, 0.0))
    with pytest.raises(hm.InputError):
        stream.update(q[:2], 8.0)
    with pytest.raises(hm.InputError):
        stream.update(q, 8.0, (0.0, 0.0))
    # a posture beyond MAX_ANGLE: the NumPy building, as the batch
    far = np.array([1e7, 0.3, 0.4])
    np.testing.assert_allclose(stream.update(far, 8.0), est.estimate(far, 8.0).forces)
    np.testing.assert_allclose(stream.update(q, 8.0, (0, 0, -9.81)), ok, atol=1e-12)


def test_cone_bound_is_a_lower_bound_on_the_nnls_residual(rng):
    """The bound that skips a square model's fit: never above the distance from ``tau``
    to the generators' cone (SciPy's NNLS), exact where the generators are orthonormal
    and one face is violated, and ``-1`` on singular generators."""
    from scipy.optimize import nnls

    from handmodel.estimation._relaxed_bounds import _cone_bound

    n = 3
    codes = np.ones(n, np.int64)  # "fixed": the generators are Fx's columns
    zeros = np.zeros((1, n, n))
    C, W, v = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)

    def bound(G, tau):
        Fx = np.ascontiguousarray(G[None])
        return _cone_bound(zeros, zeros, zeros, Fx, 0, tau, codes, np.zeros(n), 0.5, C, W, v)

    below = 0
    for _ in range(300):
        G = rng.normal(size=(n, n))
        tau = rng.normal(size=n)
        b = bound(G, tau)
        if b < 0:
            continue
        dist = nnls(G, tau)[1]
        assert b <= dist + 1e-12 * np.linalg.norm(tau)
        assert (b > 0) == np.any(np.linalg.solve(G, tau) < -1e-12)
        below += b > 0
    assert below > 100  # most random torques lie outside a random cone
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    tau = Q @ np.array([0.5, -0.3, 0.2])  # one face violated by 0.3
    np.testing.assert_allclose(bound(Q, tau), 0.3, atol=1e-14)
    np.testing.assert_allclose(nnls(Q, tau)[1], 0.3, atol=1e-14)
    singular = np.array([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]])
    assert bound(singular, tau) == -1.0
