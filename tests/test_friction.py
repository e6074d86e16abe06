"""The friction-cone estimator (method="friction_cone")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _relaxed_cases import HEIGHT, torques

import handmodel as hm
from handmodel.designs import softhand

P = softhand.DEFAULTS
MU = 0.5


def _estimator(finger, method="friction_cone", **kw):
    kw.setdefault("friction", MU)
    return hm.ContactEstimator(finger, P.ligament(), P.r, method=method, **kw)


def _solve(est, q, tau):
    """Solve with the given torques in place of r f - E - G."""
    problem = est.build(np.atleast_2d(q), 8.0)
    return est.solve(dataclasses.replace(problem, tau=np.atleast_2d(tau)))


def test_surfaces_come_from_the_collision_boxes(softhand_finger):
    surfaces = _estimator(softhand_finger).surfaces
    for s, p in zip(surfaces, softhand_finger.phalanx_info):
        # palmar face of the box, clipped to the phalanx from its axis to the next
        np.testing.assert_allclose(s.start, [0.0, 0.0, HEIGHT], atol=1e-12)
        np.testing.assert_allclose(s.end, [p.length, 0.0, HEIGHT], atol=1e-12)
        assert s.anchor == pytest.approx(0.5)


def test_paper_hypotheses_recovered_exactly(softhand_finger, rng):
    """H1*, H2*: zero tangential force explains the torques, so it is returned."""
    est = _estimator(softhand_finger)
    for _ in range(20):
        q = rng.uniform(0.05, 0.75, 3)
        lam = rng.uniform(0.2, 0.8, 3) * (rng.random(3) < 0.7)
        tau, _ = torques(softhand_finger, q, lam, np.zeros(3), np.full(3, 0.5))
        res = _solve(est, q, tau)
        np.testing.assert_allclose(res.forces[0], lam, atol=1e-9)
        np.testing.assert_allclose(res.details.tangential[0], 0.0, atol=1e-9)
        assert res.residual_norm[0] < 1e-12


def test_exact_when_the_torques_determine_friction(rng):
    """One touching phalanx, three coordinates: normal and tangential are determined."""
    finger = hm.Finger.from_urdf(softhand.BUNDLED_URDF, phalanges=["softhand_finger_distal_link"])
    est = _estimator(finger)
    for _ in range(20):
        q = rng.uniform(0.05, 0.75, 3)
        lam = rng.uniform(0.2, 0.8)
        lt = lam * MU * rng.uniform(-1, 1)
        tau, vec = torques(finger, q, [lam], [lt], [0.5])
        res = _solve(est, q, tau)
        assert res.forces[0, 0] == pytest.approx(lam, abs=1e-9)
        assert res.details.tangential[0, 0] == pytest.approx(lt, abs=1e-9)
        np.testing.assert_allclose(res.vectors[0], vec, atol=1e-9)


def test_constraints_hold_and_residual_is_what_it_says(softhand_finger, rng):
    est = _estimator(softhand_finger)
    q = rng.uniform(0.05, 0.75, (30, 3))
    problem = est.build(q, 8.0)
    tau = rng.normal(scale=0.02, size=(30, 3))  # arbitrary torques, often infeasible
    res = est.solve(dataclasses.replace(problem, tau=tau))
    assert np.all(res.forces >= 0)
    assert np.all(np.abs(res.details.tangential) <= MU * res.forces + 1e-12)
    # recompute the torques of the reported forces at the reported points
    for s in range(30):
        total = np.zeros(3)
        _, rotations, _ = softhand_finger.kinematics(q[s])
        origins, _, _ = softhand_finger.kinematics(q[s])
        for k in range(3):
            local = rotations[0, k].T @ (res.points[s, k] - origins[0, k])
            _, J = softhand_finger.point_jacobian(q[s], k, local)
            total += J[0].T @ res.vectors[s, k]
        np.testing.assert_allclose(total - tau[s], res.residual[s], atol=1e-12)


def test_least_tangential_among_exact_solutions(softhand_finger, rng):
    """Where the paper must clip, compare with an independent constrained minimiser."""
    from scipy.optimize import minimize

    est = _estimator(softhand_finger)
    checked = 0
    while checked < 5:
        q = rng.uniform(0.05, 0.75, 3)
        lam = rng.uniform(0.2, 0.8, 3)
        lt = lam * MU * rng.uniform(-1, 1, 3)
        tau, _ = torques(softhand_finger, q, lam, lt, np.full(3, 0.5))
        paper = np.linalg.solve(softhand_finger.reduced_jacobian(q), tau)
        if np.all(paper >= 0):
            continue  # normal forces explain it: the least tangential force is zero
        checked += 1
        res = _solve(est, q, tau)
        assert res.residual_norm[0] < 1e-12
        A = softhand_finger.reduced_jacobian(q)
        # tangential columns at the face midpoints, by finite differences of torques
        T = np.column_stack(
            [
                torques(softhand_finger, q, np.zeros(3), np.eye(3)[k], np.full(3, 0.5))[0]
                for k in range(3)
            ]
        )
        cons = [
            {"type": "eq", "fun": lambda x, A=A, T=T, tau=tau: A @ x[:3] + T @ x[3:] - tau},
            {"type": "ineq", "fun": lambda x: MU * x[:3] - x[3:]},
            {"type": "ineq", "fun": lambda x: MU * x[:3] + x[3:]},
        ]
        x0 = np.concatenate([res.forces[0], res.details.tangential[0]]) + 0.05
        ref = minimize(
            lambda x: x[3:] @ x[3:],
            x0,
            constraints=cons,
            bounds=[(0, None)] * 3 + [(None, None)] * 3,
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 500},
        )
        assert ref.success
        ours = res.details.tangential[0] @ res.details.tangential[0]
        assert ours <= ref.fun + 1e-9
        assert ours == pytest.approx(ref.fun, rel=1e-4, abs=1e-10)


def test_needs_a_friction_coefficient(softhand_finger):
    with pytest.raises(hm.ParameterError, match="friction=mu"):
        hm.ContactEstimator(softhand_finger, P.ligament(), P.r, method="friction_cone")
    with pytest.raises(hm.ParameterError, match="friction"):
        _estimator(softhand_finger, friction=-0.1)


def test_default_methods_unchanged_by_the_new_fields(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, P.ligament(), P.r)
    res = est.estimate(np.radians([31.94, 41.87, 59.33]) / 2, 8.0)
    assert res.details is None and res.covariance is None
    np.testing.assert_array_equal(res.vectors, res.forces[:, None] * res.directions)


def test_lexicographic_solver_on_hand_computed_problems():
    from handmodel.estimation.relaxed import lexicographic_nnls

    A = np.array([[1.0, 1.0]])
    # c0 + c1 = 2 has a segment of solutions; the penalty picks one
    np.testing.assert_allclose(lexicographic_nnls(A, [2.0], np.array([[1.0, -1.0]])), [1, 1])
    np.testing.assert_allclose(lexicographic_nnls(A, [2.0], np.array([[1.0, 0.0]])), [0, 2])
    # infeasible target (negative): the least residual is c = 0, whatever the penalty
    np.testing.assert_allclose(lexicographic_nnls(A, [-1.0], np.array([[1.0, -1.0]])), [0, 0])
    # the penalty never trades residual: stage 1 decides the fitted value
    A2 = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    c = lexicographic_nnls(A2, [1.0, 1.0], np.array([[0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(c, [1, 1, 0], atol=1e-14)


def test_surfaces_without_geometry_are_the_phalanx_axes():
    import re

    text = re.sub(r"\s*<(visual|collision)>.*?</\1>", "", softhand.finger_urdf(3))
    robot = hm.description.load(text, from_string=True)
    finger = hm.Finger.from_description(robot)
    est = _estimator(finger)
    for s, p in zip(est.surfaces, finger.phalanx_info):
        np.testing.assert_allclose(s.start, p.start, atol=1e-12)
        np.testing.assert_allclose(s.end, p.end, atol=1e-12)
        assert s.anchor == pytest.approx(0.5)
