"""Warm starts of the compiled relaxed solver, and its agreement with the reference on
fingers the kernel's shortcuts (face of the cone, span bound) could trip on.

A warm start only ever changes how a solution is found: warm and cold give the same
results to 1e-12 on long streams, smooth ones whose contacts switch on and off as well
as shuffled ones, and a wrong starting active set is caught by the KKT test."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand

pytest.importorskip("numba")

from test_fused import _held, _rounded
from test_planar_batch import _random_finger

from handmodel.estimation import relaxed_solver
from handmodel.estimation._relaxed_columns import columns
from handmodel.estimation.located import _most_relaxed, contact_models
from handmodel.estimation.relaxed_stream import RelaxedStreamingEstimator

P = softhand.DEFAULTS
MU = 0.5
G = np.array([0.0, 0.0, -9.81])


def _trajectory(finger, rng, N: int):
    """A smooth posture path, and the torques of contacts that switch on and off along
    it (piecewise-constant contact sets, smoothly varying forces at the paper's points)."""
    t = np.linspace(0.0, 1.0, N)[:, None]
    phase = rng.uniform(0, 2 * np.pi, finger.n)
    q = 0.35 + 0.3 * np.sin(2 * np.pi * (1.5 * t + phase / 7)) + 0.05 * np.sin(9 * t + phase)
    on = np.repeat(rng.random((N // 40 + 1, finger.m)) < 0.6, 40, axis=0)[:N]
    lam = on * (0.5 + 0.4 * np.sin(5 * t + phase[: finger.m]))
    tau = np.einsum("nij,nj->ni", finger.reduced_jacobian(q), lam)
    return q, tau


def _solve(finger, q, tau, method: str, warm: bool, **kw):
    """The compiled solver on columns at ``q``, torques ``tau``: (forces, tangential,
    residual, levels)."""
    est = hm.ContactEstimator(finger, P.ligament(), P.r, method=method, **kw)
    cols = columns(est, q, est.build(q, 8.0).A)
    mu = float(kw.get("friction", 0.0))
    if method == "friction_cone":
        sol = relaxed_solver.friction_cone(cols, tau, mu, threads=False, warm=warm)
    else:
        criterion = kw.get("criterion", "parameters")
        groups = contact_models(finger.m, mu, criterion)
        limits = 1e-6 * np.linalg.norm(tau, axis=1) + 1e-12
        top = _most_relaxed(groups, criterion)
        sol = relaxed_solver.located(cols, tau, mu, groups, top, limits, threads=False, warm=warm)
    return sol


CASES = [
    ("friction_cone", {"friction": MU}),
    ("located", {"friction": MU}),
    ("located", {}),
    ("located", {"friction": MU, "criterion": "contacts"}),
]


@pytest.mark.parametrize(("method", "kw"), CASES)
def test_warm_equals_cold_on_long_streams(softhand_finger, rng, method, kw):
    """Smooth with switching contacts, the model's own torques along it, and shuffled."""
    q, loads = _trajectory(softhand_finger, rng, 600)
    own = hm.ContactEstimator(softhand_finger, P.ligament(), P.r).build(q, 8.0).tau
    order = rng.permutation(len(q))
    for qq, tau in ((q, loads), (q, own), (q[order], loads[order])):
        cold = _solve(softhand_finger, qq, tau, method, False, **kw)
        warm = _solve(softhand_finger, qq, tau, method, True, **kw)
        np.testing.assert_allclose(warm.forces, cold.forces, rtol=0, atol=1e-12)
        np.testing.assert_allclose(warm.tangential, cold.tangential, rtol=0, atol=1e-12)
        np.testing.assert_allclose(warm.residual, cold.residual, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(warm.levels, cold.levels)
    if method == "located":
        # the smooth stream's contact set does switch (the chosen models differ)
        assert len({tuple(r) for r in cold.levels}) > 3


def test_stream_warm_equals_cold_and_is_used(softhand_finger, rng):
    """The streaming estimator, warm and cold, on a smooth posture path: the same
    results, and the warm start holds on most samples (it is not a no-op)."""
    q, _ = _trajectory(softhand_finger, rng, 400)
    f = 8.0 + 2.0 * np.sin(np.linspace(0, 6, len(q)))
    for kw in ({"method": "friction_cone", "friction": MU}, {"method": "located"}):
        est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, **kw)
        warm = RelaxedStreamingEstimator(est)
        cold = RelaxedStreamingEstimator(est, warm_start=False)
        hits = 0
        for s in range(len(q)):
            a = warm.update(q[s], f[s], G).copy()
            hits += warm.warm_started
            b = cold.update(q[s], f[s], G)
            assert not cold.warm_started
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
            np.testing.assert_allclose(warm.tangential, cold.tangential, rtol=0, atol=1e-12)
            np.testing.assert_allclose(warm.residual, cold.residual, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(warm.levels, cold.levels)
        assert hits > 0.5 * len(q), kw


def test_wrong_warm_start_is_detected_and_corrected(softhand_finger, rng):
    """Active sets that are wrong for the sample (all columns, none, random) fail the
    KKT test; the sample is solved cold and gives the cold result."""
    q = rng.uniform(0.05, 0.7, (20, 3))
    for kw in ({"method": "located", "friction": MU}, {"method": "friction_cone", "friction": MU}):
        est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, **kw)
        for s in range(len(q)):
            cold = RelaxedStreamingEstimator(est, warm_start=False)
            ref = cold.update(q[s], 8.0, G).copy()
            for wrong in ("all", "none", "random"):
                stream = RelaxedStreamingEstimator(est)
                stream.update(q[(s + 7) % len(q)], 3.0, G)  # another sample's active sets
                state = stream._state[:, :-1]
                if wrong == "random":
                    state[:] = rng.random(state.shape) < 0.5
                else:
                    state[:] = wrong == "all"
                got = stream.update(q[s], 8.0, G)
                np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
                np.testing.assert_allclose(stream.residual, cold.residual, rtol=0, atol=1e-12)
                np.testing.assert_array_equal(stream.levels, cold.levels)
                if kw["method"] == "friction_cone" and wrong == "all":
                    assert not stream.warm_started  # 6 columns, 3 torques: dependent


def test_warm_nnls_checks_kkt(rng):
    """The kernel's warm NNLS against its own cold solve: the cold passive set passes
    and reproduces the solution; a set missing a needed column or holding one that
    should be zero fails."""
    from handmodel.estimation._relaxed_algebra import _nnls, _nnls_warm
    from handmodel.estimation._relaxed_kernel import scratch

    ws = scratch(3, 3)[6]
    checked = 0
    for _ in range(40):
        A = rng.normal(size=(3, 12))
        b = rng.normal(size=3)
        x = np.zeros(12)
        assert _nnls(A, 3, 12, b, x, 600, ws)
        passive = ws[0][:12].copy()
        y = np.zeros(12)
        assert _nnls_warm(A, 3, 12, b, y, ws, passive)
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12)
        # independent check of the KKT conditions of the returned solution
        grad = A.T @ (b - A @ y)
        assert np.all(y >= 0) and np.all(grad <= 1e-12)
        np.testing.assert_allclose(y * grad, 0.0, atol=1e-12)
        if passive.any():
            missing = passive.copy()
            missing[np.flatnonzero(passive)[0]] = False
            assert not _nnls_warm(A, 3, 12, b, np.zeros(12), ws, missing)
            checked += 1
        extra = passive.copy()
        off = np.flatnonzero(~passive & (grad < -1e-6))
        if len(off):
            extra[off[0]] = True  # its coefficient would come out <= 0
            assert not _nnls_warm(A, 3, 12, b, np.zeros(12), ws, extra)
    assert checked > 30


def _fingers():
    return [
        *_held(),
        *_rounded(),
        ("random chain 3", _random_finger(1)),
        ("random chain 2, contacts", _random_finger(3, 2, contacts=True)),
    ]


@pytest.mark.parametrize("name", [name for name, _ in _fingers()])
def test_compiled_matches_reference_on_unusual_fingers(name, rng):
    """Held joints, axes rounded by 1e-13, random chains: forces, tangential forces and
    residuals of the compiled solver (warm and cold) within 1e-10 of the reference."""
    finger = dict(_fingers())[name]
    N = 6
    q = rng.uniform(0.05, 0.7, (N, finger.n))
    lam = rng.uniform(0.1, 1.0, (N, finger.m)) * (rng.random((N, finger.m)) < 0.6)
    tau = np.concatenate(
        [
            np.einsum("nij,nj->ni", finger.reduced_jacobian(q), lam),
            rng.normal(scale=0.02, size=(N, finger.n)),
        ]
    )
    q = np.concatenate([q, q])
    r = np.full(finger.n, 0.008)
    # on the 2-phalanx chain with arbitrary contacts, the paper's contact of the first
    # phalanx and the segment start of the second are anti-parallel at some postures:
    # the located models' penalty leaves that null direction free up to round-off
    # (|R Z| ~ 1e-17), where the second stage is ill-posed and both solvers return an
    # arbitrary point of it (the solvers agreed no better before the warm starts)
    methods = ("friction_cone",) if "contacts" in name else ("friction_cone", "located")
    for method in methods:
        out = []
        for solver in ("reference", "compiled"):
            est = hm.ContactEstimator(finger, None, r, method=method, solver=solver, friction=MU)
            out.append(est.solve(dataclasses.replace(est.build(q, 8.0), tau=tau)))
        ref, fast = out
        np.testing.assert_allclose(fast.forces, ref.forces, rtol=0, atol=1e-10, err_msg=method)
        np.testing.assert_allclose(
            fast.details.tangential, ref.details.tangential, rtol=0, atol=1e-10
        )
        np.testing.assert_allclose(fast.residual, ref.residual, rtol=0, atol=1e-10)
