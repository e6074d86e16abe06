"""The compiled solver of friction_cone and located against the reference (SciPy) one,
with the optimality conditions checked independently of both."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import minimize

import handmodel as hm
from handmodel import designs
from handmodel.designs import softhand
from handmodel.estimation._relaxed_columns import columns as planar_columns
from handmodel.estimation.relaxed import surface_columns

pytest.importorskip("numba")

P = softhand.DEFAULTS
MU = 0.5
#: Agreement of the two solvers on forces [N], locations [-] and residuals [N m].
TOL = 1e-10


def _estimator(finger, method, solver, **kw):
    return hm.ContactEstimator(finger, P.ligament(), P.r, method=method, solver=solver, **kw)


def _solve(est, q, tau):
    problem = est.build(q, 8.0)
    return est.solve(dataclasses.replace(problem, tau=tau))


def _cases(finger, rng, N, elastic=None, r=None):
    """Postures, and torques: the model's own, midpoint forces (H1*, H2*), and arbitrary."""
    q = rng.uniform(0.05, 0.7, (N, finger.n))
    A = finger.reduced_jacobian(q)
    lam = rng.uniform(0.1, 1.0, (N, finger.m)) * (rng.random((N, finger.m)) < 0.6)
    tau = np.concatenate(
        [
            hm.ContactEstimator(finger, elastic, P.r if r is None else r).build(q, 8.0).tau,
            np.einsum("nij,nj->ni", A, lam),
            rng.normal(scale=0.02, size=(N, finger.n)),
        ]
    )
    return np.concatenate([q, q, q]), tau


def _compare(finger, rng, N, method, **kw):
    q, tau = _cases(finger, rng, N, P.ligament())
    ref = _solve(_estimator(finger, method, "reference", **kw), q, tau)
    fast = _solve(_estimator(finger, method, "compiled", **kw), q, tau)
    np.testing.assert_allclose(fast.forces, ref.forces, atol=TOL)
    np.testing.assert_allclose(fast.details.tangential, ref.details.tangential, atol=TOL)
    np.testing.assert_allclose(fast.residual, ref.residual, atol=TOL)
    loaded = ref.forces > 1e-6
    np.testing.assert_allclose(
        fast.details.location[loaded], ref.details.location[loaded], atol=1e-6
    )
    return q, tau, ref, fast


def test_planar_columns_equal_the_kinematic_contraction(softhand_finger, rng):
    est = _estimator(softhand_finger, "located", "auto")
    q = rng.uniform(-0.5, 1.0, (50, 3))
    A = softhand_finger.reduced_jacobian(q)
    ref = surface_columns(softhand_finger, q, est.surfaces, A)
    new = planar_columns(est, q, A)
    for f in ("Na", "Nb", "T", "a", "b", "normals", "tangents"):
        np.testing.assert_allclose(getattr(new, f), getattr(ref, f), atol=1e-15, err_msg=f)
    # the finger's own contact cache is left as it was
    np.testing.assert_array_equal(est.build(q, 8.0).A, A)


@pytest.mark.parametrize("mu", [0.0, MU])
def test_friction_cone_matches_reference(softhand_finger, rng, mu):
    _compare(softhand_finger, rng, 40, "friction_cone", friction=mu)


@pytest.mark.parametrize("kw", [{}, {"friction": MU}, {"friction": MU, "criterion": "contacts"}])
def test_located_matches_reference(softhand_finger, rng, kw):
    _, _, ref, fast = _compare(softhand_finger, rng, 25, "located", **kw)
    same = np.all(ref.details.levels == fast.details.levels, axis=1)
    assert same.mean() > 0.95  # a different model only on ties, with the same forces


def _shipped():
    out = {"softhand_finger": hm.Finger.from_urdf(designs.URDF_DIR / "softhand_finger.urdf")}
    for name in designs.DESIGNS:
        f = hm.Finger.from_urdf(designs.URDF_DIR / name)
        if f.m != f.n:
            f = hm.Finger.from_urdf(
                designs.URDF_DIR / name, phalanges=["linkage_finger_distal_link"]
            )
        out[name] = f
    hand = hm.Hand.from_urdf(designs.URDF_DIR / "softhand_hand.urdf")
    out["softhand_hand thumb"] = hand.fingers["thumb"]
    return out


@pytest.mark.parametrize("name", sorted(_shipped()))
def test_every_shipped_design(name, rng):
    finger = _shipped()[name]
    N = 3 if finger.m > 3 else 8
    r = np.full(finger.n, 0.008)
    # midpoint and arbitrary torques (r f alone, without springs, is a degenerate
    # case where the reference's NNLS can return 1e17 N forces that explain it to 1e-17)
    q, tau = _cases(finger, rng, N, None, r)
    q, tau = q[N:], tau[N:]
    for method, kw in (("friction_cone", {"friction": MU}), ("located", {"friction": MU})):
        ests = [
            hm.ContactEstimator(finger, None, r, method=method, solver=s, **kw)
            for s in ("reference", "compiled")
        ]
        ref, fast = (_solve(e, q, tau) for e in ests)
        # the OpenHand proximal segment starts on its joint axis: a normal force there
        # has a moment of round-off (1e-18 m) only, which the reference's NNLS can scale
        # up to 1e16 N; the compiled one takes such a column as zero
        sane = np.all(ref.forces < 1e6, axis=1)
        assert sane.mean() > 0.5
        np.testing.assert_allclose(fast.forces[sane], ref.forces[sane], atol=TOL, err_msg=method)
        np.testing.assert_allclose(fast.residual[sane], ref.residual[sane], atol=TOL)
        assert np.all(fast.forces < 1e3)
        assert np.all(
            np.linalg.norm(fast.residual, axis=1)
            <= np.linalg.norm(ref.residual, axis=1) + 1e-6 * np.linalg.norm(tau, axis=1)
        )


def _generators(finger, q, k, mu, height_surface):
    """Independent generator columns of phalanx ``k`` at its anchor: ``J_p^T (n +- mu t)``
    from :meth:`Finger.point_jacobian` at the surface point (test-side derivation)."""
    s = height_surface[k]
    point = s.point(s.anchor)
    _, J = finger.point_jacobian(q, k, point)
    _, rotations, _ = finger.kinematics(q)
    R = rotations[0, k]
    n, t = R @ s.normal, R @ s.tangent
    return J[0].T @ (n + mu * t), J[0].T @ (n - mu * t)


def test_friction_cone_kkt_conditions(softhand_finger, rng):
    """Feasibility, stage-1 stationarity and complementarity, and stage-2 optimality
    against an independent SLSQP solve, on the compiled solver's results."""
    est = _estimator(softhand_finger, "friction_cone", "compiled", friction=MU)
    surfaces = est.surfaces
    q, tau = _cases(softhand_finger, rng, 10)
    res = _solve(est, q, tau)
    lam_n, lam_t = res.forces, res.details.tangential
    assert np.all(lam_n >= 0)
    assert np.all(np.abs(lam_t) <= MU * lam_n + 1e-12)
    for s in range(len(q)):
        G = np.column_stack(
            [g for k in range(3) for g in _generators(softhand_finger, q[s], k, MU, surfaces)]
        )
        c = np.column_stack([(lam_n[s] + lam_t[s] / MU) / 2, (lam_n[s] - lam_t[s] / MU) / 2])
        c = c.reshape(-1)
        r = G @ c - tau[s]
        np.testing.assert_allclose(r, res.residual[s], atol=1e-12)
        grad = G.T @ r  # gradient of ||G c - tau||^2 / 2
        scale = np.linalg.norm(G, axis=0) * max(np.linalg.norm(tau[s]), 1e-3)
        assert np.all(grad >= -1e-9 * scale), s  # stationarity: no descent direction
        np.testing.assert_allclose(c * grad, 0.0, atol=1e-9 * scale.max() * c.max())
        # stage 2: least tangential force among the minimisers (independent solver)
        opt = _least_tangential(G, G @ c, c)
        assert np.sum(lam_t[s] ** 2) <= opt + 1e-9


def _least_tangential(G, y, start):
    """``min ||lambda_t||^2`` over ``c >= 0`` with ``G c = y``, by SLSQP."""
    Tm = np.kron(np.eye(G.shape[1] // 2), [[MU, -MU]])
    opt = minimize(
        lambda x: np.sum((Tm @ x) ** 2),
        np.maximum(start, 0),
        jac=lambda x: 2 * Tm.T @ (Tm @ x),
        constraints=[{"type": "eq", "fun": lambda x: (G @ x - y) * 1e3}],
        bounds=[(0, None)] * 6,
        method="SLSQP",
        options={"ftol": 1e-16, "maxiter": 500},
    )
    return opt.fun


def test_streaming_equals_the_batch(softhand_finger, rng):
    from handmodel.estimation.relaxed_stream import RelaxedStreamingEstimator

    q = rng.uniform(0.05, 0.7, (30, 3))
    g = np.array([0.0, 0.0, -9.81])
    for kw in ({"method": "friction_cone", "friction": MU}, {"method": "located"}):
        est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r, **kw)
        batch = est.estimate(q, 8.0, g)
        stream = RelaxedStreamingEstimator(est)
        for s in range(len(q)):
            forces = stream.update(q[s], 8.0, g)
            np.testing.assert_allclose(forces, batch.forces[s], atol=1e-12)
            np.testing.assert_allclose(stream.tangential, batch.details.tangential[s], atol=1e-12)
            np.testing.assert_allclose(stream.residual, batch.residual[s], atol=1e-12)


def test_solver_option_is_checked(softhand_finger):
    with pytest.raises(hm.ParameterError, match="unknown solver 'fast'"):
        _estimator(softhand_finger, "located", "fast")
    from handmodel.estimation.relaxed_stream import RelaxedStreamingEstimator

    est = _estimator(softhand_finger, "located", "reference")
    with pytest.raises(hm.ParameterError, match="solver='auto'"):
        RelaxedStreamingEstimator(est)
    with pytest.raises(hm.ParameterError, match="StreamingEstimator"):
        RelaxedStreamingEstimator(hm.ContactEstimator(softhand_finger, None, P.r))


def test_compiled_needs_numba(softhand_finger, monkeypatch):
    from handmodel.estimation import relaxed_solver

    monkeypatch.setattr(relaxed_solver, "compiled_reason", lambda: "numba is not available")
    assert relaxed_solver.resolve_solver("auto") == "reference"
    with pytest.raises(hm.OptionalDependencyError, match="fast"):
        relaxed_solver.resolve_solver("compiled")


def test_pinocchio_backend_uses_the_kinematic_columns(rng):
    """A finger without a compiled planar chain: the columns come from its Jacobians and
    the compiled solver gives the same forces."""
    planar = hm.Finger.from_urdf(softhand.BUNDLED_URDF)
    loop = hm.Finger.from_urdf(softhand.BUNDLED_URDF, backend="pinocchio")
    from handmodel.model.backends.planar import PlanarChain

    assert not isinstance(loop.backend, PlanarChain)
    q, tau = _cases(planar, rng, 5, P.ligament())
    ests = [_estimator(f, "located", "compiled", friction=MU) for f in (planar, loop)]
    a, b = (_solve(e, q, tau) for e in ests)
    np.testing.assert_allclose(a.forces, b.forces, atol=TOL)
