"""The published SoftHand-family URDFs load as a user finds them, with their fingers,
independent coordinates and reduced quantities right (read from ../shared/hands).

What they add to the bundled hand's tests (tests/test_softhand_hand.py, which need
nothing beside the checkout): files as their authors wrote them, with meshes through
package:// paths, abduction joints that mimic the synergy, chained mimics and plugin
blocks that Pinocchio's parser rejects or ignores, and hand-scaled masses."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import HANDS, requires_hands

import handmodel as hm
from handmodel.estimation.hand import HandEstimator
from handmodel.model.hand import Hand

pytestmark = requires_hands()

FIVE = ("thumb", "index", "middle", "ring", "little")
V12 = "softhands_description/softhands_v1_2_research.urdf"


def _load(name: str) -> Hand:
    if name == "soft_hand":
        return Hand.from_urdf(HANDS / "soft_hand_description/soft_hand.urdf", package_dirs=[HANDS])
    if name == "qbhand":
        return Hand.from_urdf(HANDS / "qb_hand_description/qbhand.urdf", package_dirs=[HANDS])
    # no meshes ship with this file: the distal phalanges are given a 20 mm tip
    return Hand.from_urdf(
        HANDS / V12, palm="right_hand_v1_2_research_palm_link", tips=(0.02, 0.0, 0.0)
    )


@pytest.fixture(scope="module", params=["soft_hand", "qbhand", "softhands_v1_2"])
def hand(request) -> Hand:
    return _load(request.param)


def _posture(hand: Hand, rng, frac=(0.1, 0.9)) -> np.ndarray:
    parts = []
    for f in hand.fingers.values():
        lo, hi = f.lower, f.upper
        parts.append(lo + (hi - lo) * rng.uniform(*frac, size=f.n))
    return np.concatenate(parts)


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def test_fingers_and_coordinates(hand):
    assert tuple(hand.fingers) == FIVE
    for name, f in hand.fingers.items():
        want = 2 if name == "thumb" else 3
        assert f.n == want and f.m == want, name
        # every phalanx is a link of this finger and has a positive length
        assert all(name in p for p in f.phalanges)
        assert all(p.length > 0.005 for p in f.phalanx_info)
        # each coordinate drives two revolute halves with multiplier 1 (rolling joints)
        rows = [f.robot.movable_joints.index(j) for j in f.joints]
        np.testing.assert_array_equal(np.sort(f.S[rows].sum(axis=0)), [2.0] * f.n)
    # the abduction (knuckle) joints are held and reported, never dropped
    own = {j for chain in hand.chains.values() for j in chain}
    abd = [j for j in hand.locked if j in own]
    assert len(abd) == 5 and all("abd" in j or "knuckle" in j for j in abd)
    assert hand.n == 14


def test_soft_hand_synergy_is_transmission_not_constraint():
    hand = _load("soft_hand")
    assert hand.synergy_joints == ("soft_hand_synergy_joint",)
    # the file's multipliers: joint range 0.785 rad, thumb inner 1.021 (README table)
    r = hand.synergy_ratios()
    np.testing.assert_allclose(r["thumb"], [1.0210176124166828, 0.7853981633974483])
    np.testing.assert_allclose(r["index"], [0.7853981633974483] * 3)
    # every finger moves freely: a flexion joint does not follow another finger's
    q = np.zeros(hand.n)
    q[hand.slices["index"]] = [0.3, 0.0, 0.0]
    full = dict(zip(hand.robot.movable_joints, hand.full_configuration(q)))
    assert full["soft_hand_index_inner_joint"] == pytest.approx(0.3)
    assert full["soft_hand_index_inner_joint_mimic"] == pytest.approx(0.3)
    assert full["soft_hand_middle_inner_joint"] == 0.0


def test_abduction_follows_a_held_synergy():
    hand = Hand.from_urdf(
        HANDS / "qb_hand_description/qbhand.urdf",
        locked={"qbhand_synergy_joint": 0.5},
        package_dirs=[HANDS],
    )
    # qbhand.urdf: knuckles mimic the synergy with -0.2, 0, 0.2, 0.4 and the thumb 2.542
    assert hand.locked["qbhand_index_knuckle_joint"] == pytest.approx(-0.1)
    assert hand.locked["qbhand_little_knuckle_joint"] == pytest.approx(0.2)
    assert hand.locked["qbhand_thumb_knuckle_joint"] == pytest.approx(1.271)
    full = dict(zip(hand.robot.movable_joints, hand.full_configuration(np.zeros(hand.n))))
    assert full["qbhand_ring_knuckle_joint"] == pytest.approx(0.1)


def test_v1_2_plugin_block_read_in():
    hand = _load("softhands_v1_2")
    assert [p.namespace for p in hand.plugins] == [
        "left_hand_v1_2_research",
        "right_hand_v1_2_research",
    ]
    p = hand.plugins[1]
    assert p.r_finger == pytest.approx(0.0033) and p.R_pulley == pytest.approx(0.0053)
    # the file's synS_index_j2..j4 and synS_thumb_j2..j3
    r = hand.synergy_ratios()
    np.testing.assert_allclose(r["index"], [1.57, 1.25, 0.8])
    np.testing.assert_allclose(r["thumb"], [1.2, 1.2])
    # k_thumb_j2 = 0.8, k_thumb_j3 = 1.6 N m/rad, on both halves of each rolling joint
    np.testing.assert_allclose(hand.plugin_stiffness()["thumb"], [1.6, 3.2])
    # with no <mimic> at all, the *_virtual_joint halves are still rigid
    assert hand.split.rigid["right_hand_v1_2_research_index_middle_virtual_joint"].master == (
        "right_hand_v1_2_research_index_middle_joint"
    )


def test_v1_2_both_hands_and_palm_choice():
    both = Hand.from_urdf(HANDS / V12, tips=(0.02, 0.0, 0.0))
    assert len(both.fingers) == 10 and len(both.palms) == 2
    with pytest.raises(hm.FingerError, match="no finger leaves link"):
        Hand.from_urdf(HANDS / V12, palm="world", tips=(0.02, 0.0, 0.0))


def test_reduced_jacobian_is_full_jacobian_times_S(hand, rng):
    import pinocchio as pin

    model = hand.model
    data = model.createData()
    q = _posture(hand, rng)
    full = hand.full_configuration(q)
    pin.computeJointJacobians(model, data, full)
    pin.framesForwardKinematics(model, data, full)
    for name, f in hand.fingers.items():
        qf = q[hand.slices[name]]
        rows = [f.robot.movable_joints.index(j) for j in f.joints]
        np.testing.assert_allclose(f.full_configuration(qf)[rows], full[rows], atol=1e-15)
        A = np.empty((f.n, f.m))
        for k, c in enumerate(f.contacts):
            fid = model.getFrameId(c.link, pin.BODY)
            J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            R = data.oMf[fid].rotation
            Jp = J6[:3] - _skew(R @ c.point) @ J6[3:]
            A[:, k] = (Jp @ f.S).T @ (R @ c.direction)
        np.testing.assert_allclose(f.reduced_jacobian(qf), A, atol=1e-12, rtol=1e-10)


def test_gravity_is_S_transpose_full_gravity(hand, rng):
    import pinocchio as pin

    model = hand.model
    data = model.createData()
    q = _posture(hand, rng)
    full = hand.full_configuration(q)
    g = np.array([0.3, -9.0, -3.0])
    saved = model.gravity.linear.copy()
    model.gravity.linear = g
    try:
        g_full = pin.computeGeneralizedGravity(model, data, full).copy()
    finally:
        model.gravity.linear = saved
    G = hand.gravity(q, g)
    for name, f in hand.fingers.items():
        np.testing.assert_allclose(G[name], f.S.T @ g_full, atol=1e-12, rtol=1e-10)
        assert np.linalg.norm(G[name]) > 0


def test_contact_points_finite_differences(hand, rng):
    q = _posture(hand, rng, (0.2, 0.8))
    h = 1e-6
    for name, f in hand.fingers.items():
        qf = q[hand.slices[name]]
        _, d, J = f.contact_frames(qf)
        A = f.reduced_jacobian(qf)
        for k in range(f.n):
            e = np.zeros(f.n)
            e[k] = h
            fd = (f.contact_points(qf + e) - f.contact_points(qf - e)) / (2 * h)
            np.testing.assert_allclose(fd, J[0, :, :, k], atol=1e-9)
            np.testing.assert_allclose(np.einsum("mc,mc->m", d[0], fd), A[k], atol=1e-9)


def test_estimator_exact_under_H1_H2(hand, rng):
    """tau = J_r^T lambda_true at a random posture; springs chosen so that the posture is
    in balance: the estimator recovers lambda_true from (q, f, g)."""
    q = _posture(hand, rng, (0.2, 0.8))
    g = np.array([0.0, 0.0, -9.81])
    lam = {k: rng.uniform(0.2, 2.0, f.m) for k, f in hand.fingers.items()}
    tr = hand.transmission(0.0033)
    A = hand.reduced_jacobians(q)
    G = hand.gravity(q, g)
    qs = hand.split_q(q)
    need = {k: A[k] @ lam[k] + G[k] for k in hand.fingers}
    f = 2.0 * max(np.max(need[k] / tr[k].r) for k in hand.fingers) + 1.0
    elastic = {
        k: hm.LinearSpring((tr[k].r * f - need[k]) / qs[k]) for k in hand.fingers
    }  # E = K q balances the rest
    for k in hand.fingers:
        assert np.all(elastic[k].k > 0)
    est = HandEstimator(hand, elastic, tr).estimate(q, f, g)
    for k in hand.fingers:
        np.testing.assert_allclose(est[k].forces, lam[k], rtol=1e-9, atol=1e-9)
        assert est[k].valid
    assert est.valid and est.residual_norm < 1e-9
    assert est.forces.shape == (14,)


def test_meshes_found_through_package_dirs():
    hand = _load("soft_hand")
    link = hand.robot.link("soft_hand_index_distal_link")
    fname = link.visuals[0].geometry.mesh.filename
    assert fname.startswith("package://soft_hand_description/")
    assert (HANDS / fname[len("package://") :]).is_file()
    assert hand.robot.package_dirs == (str(HANDS),)


def test_unphysical_masses_overridden(hand):
    links = [lk for lk in hand.robot.links if hand.robot.link(lk).inertial is not None]
    masses = {
        lk: 2.0 * hand.robot.link(lk).inertial.mass
        for lk in links
        if hand.robot.link(lk).inertial.mass > 0
    }
    heavier = hand.with_masses(masses)
    q = np.full(hand.n, 0.3)
    g = (0.0, 0.0, -9.81)
    G0, G1 = hand.gravity(q, g), heavier.gravity(q, g)
    for k in hand.fingers:
        # twice every mass, same centres of mass: twice the gravity torques
        np.testing.assert_allclose(G1[k], 2 * G0[k], rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(heavier[k].masses, 2 * hand[k].masses, rtol=1e-12)
    # the original is untouched
    np.testing.assert_allclose(hand.gravity(q, g)["index"], G0["index"])
