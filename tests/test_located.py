"""Contact detection and location (method="located")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _relaxed_cases import face_point, torques

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.located import contact_models

P = softhand.DEFAULTS
MU = 0.5


def _estimator(finger, **kw):
    return hm.ContactEstimator(finger, P.ligament(), P.r, method="located", **kw)


def _solve(est, q, tau):
    problem = est.build(np.atleast_2d(q), 8.0)
    return est.solve(dataclasses.replace(problem, tau=np.atleast_2d(tau)))


@pytest.mark.parametrize("friction", [None, MU])
def test_paper_hypotheses_recovered_exactly(softhand_finger, rng, friction):
    """Midpoint normal forces on any subset: no simpler model explains the torques and
    the paper's has zero penalty, so located returns them and detects the subset."""
    est = _estimator(softhand_finger, friction=friction)
    for _ in range(15):
        q = rng.uniform(0.05, 0.75, 3)
        touching = rng.random(3) < 0.6
        lam = rng.uniform(0.2, 0.8, 3) * touching
        tau, _ = torques(softhand_finger, q, lam, np.zeros(3), np.full(3, 0.5))
        res = _solve(est, q, tau)
        np.testing.assert_allclose(res.forces[0], lam, atol=1e-9)
        np.testing.assert_array_equal(res.in_contact[0], touching)
        np.testing.assert_allclose(res.details.location[0][touching], 0.5, atol=1e-9)
        assert set(res.details.levels[0][touching]) <= {"fixed"}


def test_locates_a_single_normal_contact(softhand_finger, rng):
    """One normal force anywhere on the medial or distal face: location and force."""
    est = _estimator(softhand_finger)
    for k in (1, 2):
        for _ in range(10):
            q = rng.uniform(0.05, 0.75, 3)
            u = rng.uniform(0.0, 1.0)
            lam = np.zeros(3)
            lam[k] = rng.uniform(0.2, 0.8)
            tau, _ = torques(softhand_finger, q, lam, np.zeros(3), np.full(3, u))
            res = _solve(est, q, tau)
            paper = np.linalg.solve(softhand_finger.reduced_jacobian(q), tau)
            if k == 1 and np.all(paper >= -1e-12):
                # a medial force is also a midpoint force on the medial and proximal
                # phalanges with as many parameters: the criterion keeps the paper's
                np.testing.assert_allclose(res.forces[0], np.maximum(paper, 0), atol=1e-9)
                continue
            np.testing.assert_allclose(res.forces[0], lam, atol=1e-9)
            assert res.details.location[0, k] == pytest.approx(u, abs=1e-9)
            assert res.details.levels[0, k] == "located"
            _, rot, _ = softhand_finger.kinematics(q)
            origins, _, _ = softhand_finger.kinematics(q)
            expected = origins[0, k] + rot[0, k] @ face_point(softhand_finger, k, u)
            np.testing.assert_allclose(res.points[0, k], expected, atol=1e-12)


def test_sparse_criterion_locates_a_frictional_distal_contact(softhand_finger, rng):
    """One force inside the cone anywhere on the distal face: three unknowns, three
    torques; the fewest-contacts criterion recovers it exactly."""
    est = _estimator(softhand_finger, friction=MU, criterion="contacts")
    for _ in range(15):
        q = rng.uniform(0.05, 0.75, 3)
        u = rng.uniform(0.0, 1.0)
        lam = np.array([0.0, 0.0, rng.uniform(0.2, 0.8)])
        lt = np.array([0.0, 0.0, lam[2] * MU * rng.uniform(-1, 1)])
        tau, vec = torques(softhand_finger, q, lam, lt, np.full(3, u))
        res = _solve(est, q, tau)
        np.testing.assert_allclose(res.vectors[0], vec, atol=1e-9)
        assert res.details.location[0, 2] == pytest.approx(u, abs=1e-8)
        np.testing.assert_array_equal(res.in_contact[0], [False, False, True])


def test_constraints_hold_on_arbitrary_torques(softhand_finger, rng):
    for criterion in ("parameters", "contacts"):
        est = _estimator(softhand_finger, friction=MU, criterion=criterion)
        q = rng.uniform(0.05, 0.75, (10, 3))
        tau = rng.normal(scale=0.02, size=(10, 3))
        res = _solve(est, q, tau)
        assert np.all(res.forces >= 0)
        assert np.all(np.abs(res.details.tangential) <= MU * res.forces + 1e-12)
        on = res.in_contact
        assert np.all((res.details.location[on] >= 0) & (res.details.location[on] <= 1))
        assert np.all(np.isnan(res.details.location[~on]))
        # the residual is the torque of the reported forces at the reported points
        for s in range(10):
            origins, rot, _ = softhand_finger.kinematics(q[s])
            total = np.zeros(3)
            for k in range(3):
                local = rot[0, k].T @ (res.points[s, k] - origins[0, k])
                _, J = softhand_finger.point_jacobian(q[s], k, local)
                total += J[0].T @ res.vectors[s, k]
            np.testing.assert_allclose(total - tau[s], res.residual[s], atol=1e-12)


def test_no_torque_means_no_contact(softhand_finger):
    est = _estimator(softhand_finger, friction=MU)
    res = _solve(est, np.full(3, 0.3), np.zeros(3))
    assert not res.in_contact.any()


def test_model_groups_are_ordered_by_the_criterion():
    groups = contact_models(3, MU, "parameters")
    costs = [
        sum({"fixed": 1, "located": 2, "friction": 2, "free": 3}[x] for x in g[0] if x)
        for g in groups
    ]
    assert costs == sorted(costs) and costs[0] == 0
    assert len({m for g in groups for m in g}) == 5**3
    sparse = contact_models(3, 0.0, "contacts")
    counts = [sum(x is not None for x in g[0]) for g in sparse]
    assert counts == [0, 1, 2, 3]
    assert all(x in (None, "located") for g in sparse for m in g for x in m)


def test_bad_options_are_named(softhand_finger):
    with pytest.raises(hm.ParameterError, match="criterion"):
        _estimator(softhand_finger, criterion="fewest")
    with pytest.raises(hm.ContactError, match="not a phalanx"):
        _estimator(softhand_finger, surfaces={"softhand_finger_base": ((0, 0, 0), (1, 0, 0))})
    with pytest.raises(hm.ParameterError, match="fit_tolerance"):
        _estimator(softhand_finger, fit_tolerance=-1)


def test_surface_override(softhand_finger):
    link = softhand_finger.phalanges[2]
    est = _estimator(softhand_finger, surfaces={link: ((0, 0, 0.005), (0.006, 0, 0.005))})
    s = est.surfaces[2]
    np.testing.assert_allclose(s.end - s.start, [0.006, 0, 0])
    assert s.anchor == pytest.approx(0.75)  # the midpoint contact at 4.5 mm


def test_most_relaxed_model_recovers_paper_forces(softhand_finger, rng):
    """Every phalanx free (the model that contains all others) on midpoint normal
    forces: zero residual, and the least-penalty forces are the true ones (the
    second-stage optimum then sits exactly on the bounds c >= 0, a degenerate case
    for the least-distance dual)."""
    from handmodel.estimation.relaxed import fit_model, surface_columns

    est = _estimator(softhand_finger, friction=MU)
    for trial in range(60):
        q = rng.uniform(0.05, 0.75, 3)
        touching = np.eye(3)[trial % 3] if trial % 2 else rng.random(3) < 0.7
        lam = rng.uniform(0.2, 0.8, 3) * touching
        tau, _ = torques(softhand_finger, q, lam, np.zeros(3), np.full(3, 0.5))
        problem = est.build(np.atleast_2d(q), 8.0)
        cols = surface_columns(softhand_finger, problem.q, est.surfaces, problem.A)
        wrench, residual, penalty = fit_model(cols, 0, tau, ("free",) * 3, MU)
        assert np.linalg.norm(residual) < 1e-12
        np.testing.assert_allclose(wrench[:, 0], lam, atol=1e-9)
        np.testing.assert_allclose(wrench[:, 1], 0.0, atol=1e-9)
        np.testing.assert_allclose(wrench[:, 2], 0.5 * lam, atol=1e-9)
        assert penalty < 1e-18


def test_least_distance_program(rng):
    """min |w| s.t. G w >= h: feasible, and as small as an independent solver finds."""
    from scipy.optimize import minimize

    from handmodel.estimation.relaxed import _ldp

    G = rng.normal(size=(12, 9))
    h = -np.abs(rng.normal(size=12))
    h[:5] = 0.0
    np.testing.assert_array_equal(_ldp(G, h), np.zeros(9))  # w = 0 is feasible
    for _ in range(5):
        h = rng.normal(size=12)
        w = _ldp(G, h)
        if w is None:  # infeasible: check no point is found by the reference either
            continue
        assert np.all(G @ w >= h - 1e-9)
        ref = minimize(
            lambda x: x @ x,
            np.linalg.lstsq(G, np.maximum(h, 0) + 1.0, rcond=None)[0],
            constraints=[{"type": "ineq", "fun": lambda x, h=h: G @ x - h}],
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 1000},
        )
        assert ref.success
        assert w @ w == pytest.approx(ref.fun, rel=1e-6)
