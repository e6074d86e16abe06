"""The held object's balance stacked with the fingers' torque balances."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import urdf
from handmodel.designs import softhand
from handmodel.estimation.object_balance import (
    HeldObject,
    ObjectBalanceEstimator,
)
from handmodel.exceptions import InputError, ParameterError, UnknownNameError
from handmodel.sim.mujoco.objects import GRIPPER_URDF
from handmodel.sim.mujoco.record import gripper_fingers

P = softhand.DEFAULTS
G = np.array([0.0, 0.0, -9.81])
Q = {"left": np.array([0.20, 0.30, 0.35]), "right": np.array([0.25, 0.30, 0.30])}


@pytest.fixture(scope="module")
def estimators():
    fingers = gripper_fingers(urdf.load(GRIPPER_URDF))
    return {k: hm.ContactEstimator(f, P.ligament(), P.r) for k, f in fingers.items()}


def _balanced_grasp(estimators, lam):
    """Per-finger problems whose torques are exactly ``A lambda`` and an object (mass,
    centre) that ``lambda`` holds in balance in the x-z plane, derived here from the
    contact points alone."""
    problems = {k: e.build(Q[k], 5.0, G) for k, e in estimators.items()}
    pts = np.concatenate([problems[k].points[0] for k in estimators])
    dirs = np.concatenate([problems[k].directions[0] for k in estimators])
    F = lam[:, None] * dirs  # forces on the object [N]
    total = F.sum(axis=0)
    # the weight balances the in-plane resultant: m g = -total, with g along -z only if
    # total is along +z; pick gravity along -total instead (any direction in the plane)
    total[1] = 0.0
    g = -total / np.linalg.norm(total) * 9.81
    mass = np.linalg.norm(total) / 9.81
    # moment about c: sum (p - c) x F = M0 - c x total; its y component vanishes for c on
    # a line: pick c = p0 + s * perp with s solving the y equation
    M0y = sum(np.cross(p, f)[1] for p, f in zip(pts, F))
    # (c x total)_y = c_z t_x - c_x t_z
    tx, tz = total[0], total[2]
    cx = 0.0
    cz = (M0y + cx * tz) / tx if abs(tx) > 1e-9 else None
    if cz is None:  # total along z: solve for c_x instead
        cz = 0.05
        cx = (cz * tx - M0y) / tz
    center = np.array([cx, 0.0, cz])
    out = {}
    offset = 0
    for k, p in problems.items():
        m = p.A.shape[2]
        tau = np.einsum("nij,j->ni", p.A, lam[offset : offset + m])
        out[k] = dataclasses.replace(p, tau=tau)
        offset += m
    return out, mass, center, g


def _moment_y(pts, dirs, lam, center):
    return sum(np.cross(p - center, lk * d)[1] for p, d, lk in zip(pts, dirs, lam))


def test_exact_recovery_on_a_balanced_two_finger_grasp(estimators):
    lam = np.array([0.8, 0.0, 1.2, 0.5, 0.9, 0.0])
    problems, mass, center, g = _balanced_grasp(estimators, lam)
    est = ObjectBalanceEstimator(estimators, HeldObject(mass, center))
    sol = est.solve(est.assemble(problems, g))
    np.testing.assert_allclose(sol.forces, lam, atol=1e-9)
    assert sol.consistent and sol.valid and sol.determined
    np.testing.assert_allclose(sol.object_residual, 0.0, atol=1e-9)
    np.testing.assert_allclose(sol.torque_residual, 0.0, atol=1e-10)  # torques ~1e-2 N m
    assert sol.object_rows == ("object:force e1", "object:force e2", "object:moment n")
    assert set(sol.per_finger()) == {"left", "right"}


def test_object_rows_match_forces_and_moments_computed_here(estimators):
    rng = np.random.default_rng(3)
    center = np.array([0.004, 0.0, 0.03])
    mass = 0.12
    est = ObjectBalanceEstimator(estimators, HeldObject(mass, center), plane_normal=None)
    prob = est.build(Q, 5.0, G)
    pts = np.concatenate([prob.fingers[k].points[0] for k in estimators])
    dirs = np.concatenate([prob.fingers[k].directions[0] for k in estimators])
    for _ in range(5):
        lam = rng.uniform(0, 2, len(pts))
        rows = prob.M[0, prob.n_torque :] @ lam - prob.b[0, prob.n_torque :]
        force = sum(lk * d for lk, d in zip(lam, dirs)) + mass * G
        moment = sum(np.cross(p - center, lk * d) for p, d, lk in zip(pts, dirs, lam))
        np.testing.assert_allclose(rows[:3], force, atol=1e-14)
        np.testing.assert_allclose(rows[3:], moment, atol=1e-15)
    assert prob.rows[-6:] == tuple(f"object:{a} {c}" for a in ("force", "moment") for c in "xyz")
    # the planar rows are the in-plane force components and the moment about y
    planar = ObjectBalanceEstimator(estimators, HeldObject(mass, center)).build(Q, 5.0, G)
    lam = rng.uniform(0, 2, len(pts))
    rows = planar.M[0, planar.n_torque :] @ lam - planar.b[0, planar.n_torque :]
    force = sum(lk * d for lk, d in zip(lam, dirs)) + mass * G
    assert np.isclose(np.hypot(rows[0], rows[1]), np.hypot(force[0], force[2]), atol=1e-14)
    assert np.isclose(abs(rows[2]), abs(_moment_y(pts, dirs, lam, center)), atol=1e-15)
    # torque rows: each finger's own contact map on its own columns
    np.testing.assert_array_equal(planar.M[0, :3, :3], planar.fingers["left"].A[0])
    np.testing.assert_array_equal(planar.M[0, :3, 3:], 0.0)
    np.testing.assert_array_equal(planar.b[0, 3:6], planar.fingers["right"].tau[0])


def test_object_equations_disambiguate_an_underdetermined_finger(estimators):
    lam = np.array([0.8, 0.4, 1.2, 0.5, 0.9, 0.3])
    problems, mass, center, g = _balanced_grasp(estimators, lam)
    # the left finger coupled: one coordinate driving all three joints equally, its
    # contact map the sum of the rows (S^T A with S = ones), one torque for 3 forces
    p = problems["left"]
    coupled = dataclasses.replace(
        p, A=p.A.sum(axis=1, keepdims=True), tau=p.tau.sum(axis=1, keepdims=True)
    )
    problems = dict(problems, left=coupled)
    assert np.linalg.matrix_rank(coupled.A[0]) == 1  # alone: 3 forces, 1 equation
    est = ObjectBalanceEstimator(estimators, HeldObject(mass, center))
    prob = est.assemble(problems, g)
    assert prob.M.shape[1:] == (1 + 3 + 3, 6)
    sol = est.solve(prob)
    assert sol.determined and sol.rank == 6
    np.testing.assert_allclose(sol.forces, lam, atol=1e-8)
    # both fingers coupled: 1 + 1 + 3 rows for 6 forces, flagged, not hidden
    p = problems["right"]
    both = dict(
        problems,
        right=dataclasses.replace(
            p, A=p.A.sum(axis=1, keepdims=True), tau=p.tau.sum(axis=1, keepdims=True)
        ),
    )
    sol2 = est.solve(est.assemble(both, g))
    assert sol2.rank == 5 and not sol2.determined and sol2.ill_conditioned and not sol2.valid


def test_inconsistent_object_is_flagged(estimators):
    lam = np.array([0.8, 0.0, 1.2, 0.5, 0.9, 0.0])
    problems, mass, center, g = _balanced_grasp(estimators, lam)
    est = ObjectBalanceEstimator(estimators, HeldObject(3 * mass, center))
    sol = est.solve(est.assemble(problems, g))
    assert not sol.consistent and not sol.valid
    assert np.linalg.norm(sol.torque_residual) > 10 * est.torque_sigma
    # a loose mass (sigma) lets the torques win: the forces come back, the residual is
    # the weight's mismatch and within three sigma
    loose = HeldObject(3 * mass, center, mass_sigma=2 * mass)
    est = ObjectBalanceEstimator(estimators, loose)
    sol = est.solve(est.assemble(problems, g))
    np.testing.assert_allclose(sol.forces, lam, atol=1e-3)
    assert sol.consistent


def test_batched_build_matches_single_samples(estimators):
    q = {k: np.stack([v, v + 0.02]) for k, v in Q.items()}
    held = HeldObject(0.1, [[0.0, 0.0, 0.03], [0.001, 0.0, 0.031]])
    est = ObjectBalanceEstimator(estimators, held)
    both = est.estimate(q, [5.0, 6.0], G)
    for i in range(2):
        one = ObjectBalanceEstimator(estimators, HeldObject(0.1, held.center[i]))
        single = one.estimate({k: v[i] for k, v in q.items()}, [5.0, 6.0][i], G)
        np.testing.assert_allclose(both.forces[i], single.forces, atol=1e-12)
        assert single.forces.shape == (6,)


def test_hand_estimator_input(estimators):
    hand = hm.Hand.from_urdf(GRIPPER_URDF)
    he = hm.HandEstimator(hand, P.ligament(), hand.transmission(P.r[0]))
    est = ObjectBalanceEstimator(he, HeldObject(0.1, (0.0, 0.0, 0.03)))
    qv = np.concatenate([Q[k] for k in hand.fingers])
    a = est.estimate(qv, 5.0, G)
    b = est.estimate({k: Q[k] for k in hand.fingers}, 5.0, G)
    np.testing.assert_array_equal(a.forces, b.forces)


def test_bad_inputs(estimators):
    with pytest.raises(ParameterError, match="mass"):
        HeldObject(-0.1, (0, 0, 0))
    with pytest.raises(ParameterError, match="mass_sigma"):
        HeldObject(0.1, (0, 0, 0), mass_sigma=float("nan"))
    with pytest.raises(InputError, match="center"):
        HeldObject(0.1, (0, 0))
    with pytest.raises(InputError, match="center"):
        HeldObject(0.1, np.zeros((2, 2)))
    with pytest.raises(InputError, match="NaN"):
        HeldObject(0.1, (0, float("nan"), 0))
    est = ObjectBalanceEstimator(estimators, HeldObject(0.1, (0, 0, 0.03)))
    with pytest.raises(UnknownNameError, match="thumb"):
        est.build({**Q, "thumb": np.zeros(3)}, 5.0, G)
    with pytest.raises(UnknownNameError, match="right"):
        est.build({"left": Q["left"]}, 5.0, G)
    with pytest.raises(InputError, match="q must be"):
        est.build(np.zeros(6), 5.0, G)
    three = ObjectBalanceEstimator(estimators, HeldObject(0.1, np.zeros((3, 3))))
    with pytest.raises(InputError, match="3 rows but there are 1"):
        three.build(Q, 5.0, G)
    with pytest.raises(ParameterError, match="plane_normal"):
        ObjectBalanceEstimator(estimators, HeldObject(0.1, (0, 0, 0)), plane_normal=(0, 0, 0))
    with pytest.raises(ParameterError, match="torque_sigma"):
        ObjectBalanceEstimator(estimators, HeldObject(0.1, (0, 0, 0)), torque_sigma=0)
    with pytest.raises(ParameterError, match="ContactEstimator"):
        ObjectBalanceEstimator({"left": object()}, HeldObject(0.1, (0, 0, 0)))
    with pytest.raises(ParameterError, match="HeldObject"):
        ObjectBalanceEstimator(estimators, 0.1)


# ---------------------------------------------------------------------- friction cones
def test_friction_columns_match_point_jacobians(estimators):
    mu = 0.7
    est = ObjectBalanceEstimator(estimators, HeldObject(0.1, (0, 0, 0.03)), friction=mu)
    prob = est.build(Q, 5.0, G)
    col = 0
    for k, e in estimators.items():
        _, rotations, _ = e.finger.kinematics(Q[k])
        for j, s in enumerate(e.surfaces):
            pos, J = e.finger.point_jacobian(Q[k], j, s.point(s.anchor))
            n = rotations[0, j] @ s.normal
            t = rotations[0, j] @ s.tangent
            rows = slice(0, 3) if k == "left" else slice(3, 6)
            for sign in (1, -1):
                expected = J[0].T @ (n + sign * mu * t)  # generalised force per newton
                np.testing.assert_allclose(prob.M[0, rows, col], expected, atol=1e-13)
                other = slice(3, 6) if k == "left" else slice(0, 3)
                np.testing.assert_array_equal(prob.M[0, other, col], 0.0)
                # the object's in-plane force and moment about y from that edge
                f_obj = n + sign * mu * t
                m_y = np.cross(pos[0] - np.array([0, 0, 0.03]), f_obj)[1]
                rows_obj = prob.M[0, 6:9, col]
                assert np.isclose(np.hypot(*rows_obj[:2]), np.hypot(f_obj[0], f_obj[2]))
                assert np.isclose(abs(rows_obj[2]), abs(m_y), atol=1e-15)
                col += 1
    assert prob.M.shape[1:] == (6 + 3 + 6, 12)  # torques, object, tangential prior
    assert prob.rows[-1].startswith("prior:tangential right:")


def test_friction_fits_forces_inside_the_cone(estimators):
    mu = 0.8
    # normal and tangential forces built here, inside the cone, balancing an object
    lam = np.array([0.8, 0.0, 1.2, 0.5, 0.9, 0.0])
    lt = np.array([0.3, 0.0, -0.5, -0.2, 0.4, 0.0])
    probe = ObjectBalanceEstimator(estimators, HeldObject(0.0, (0, 0, 0)), friction=mu)
    base = probe.build(Q, 5.0, G)
    plus, minus = (lam + lt / mu) / 2, (lam - lt / mu) / 2
    coef = np.stack([plus, minus], axis=1).reshape(-1)
    assert np.all(coef >= 0)
    vecs = base.M[0, 6:8]  # in-plane force rows per unit coefficient
    total = vecs @ coef  # in-plane resultant on the object, plane axes [N]
    moment = base.M[0, 8] @ coef  # about the origin [N m]
    mass = np.linalg.norm(total) / 9.81
    e1, e2 = _plane_axes()
    g = -(total[0] * e1 + total[1] * e2) / mass
    # centre on the resultant's line so that the moment about it vanishes
    r_perp = np.cross([0.0, 1.0, 0.0], total[0] * e1 + total[1] * e2)
    center = -moment * r_perp / np.dot(total, total)
    tau = {k: base.M[:, sl, :] @ coef for k, sl in (("left", slice(0, 3)), ("right", slice(3, 6)))}
    problems = {k: dataclasses.replace(p, tau=tau[k]) for k, p in base.fingers.items()}
    est = ObjectBalanceEstimator(
        estimators, HeldObject(mass, center), friction=mu, tangential_sigma=100.0
    )
    sol = est.solve(est.assemble(problems, g))
    assert sol.consistent
    np.testing.assert_allclose(sol.object_residual, 0.0, atol=1e-8)
    assert np.all(np.abs(sol.tangential) <= mu * sol.forces + 1e-12)
    assert not sol.determined  # 12 unknowns, 9 equations: the prior picks one
    assert sol.rank == 9


def _plane_axes():
    """The plane axes ``object_rows`` uses for the normal +y: e1 = y x z, e2 = y x e1."""
    n = np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, [0.0, 0.0, 1.0])
    return e1, np.cross(n, e1)


def test_friction_needs_a_plane(estimators):
    with pytest.raises(ParameterError, match="planar"):
        ObjectBalanceEstimator(
            estimators, HeldObject(0.1, (0, 0, 0)), friction=0.5, plane_normal=None
        )
    with pytest.raises(ParameterError, match="friction"):
        ObjectBalanceEstimator(estimators, HeldObject(0.1, (0, 0, 0)), friction=-1.0)
