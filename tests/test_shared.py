"""One motor across fingers: fingers that share a coordinate load as one hand, and the
hand's balance is solved over its independent coordinates.

Checked by independent routes: Pinocchio's full-model Jacobians times the coupling matrix
``S`` and ``S^T g_full``; central differences of contact points and of the potential
energy computed by the tests' own URDF reading (``tests/_urdf_reference.py``: its own
mimic composition and forward kinematics); the force range of one equation in closed
form; exact recovery of synthetic forces when the added grasp hypothesis holds.

``tests/data/one_motor_gripper.urdf`` (two fingers, one motor joint, a chain of mimics)
runs everywhere; the Robotiq files in ``../shared/hands/third_party`` where present
(skipped, naming the folder, where absent).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from _urdf_reference import Reference

import handmodel as hm
from handmodel import cli
from handmodel.exceptions import LimitsWarning

GRIPPER = Path(__file__).parent / "data" / "one_motor_gripper.urdf"
THIRD = Path(__file__).resolve().parents[1].parent / "shared" / "hands" / "third_party"
ROBOTIQ = sorted(THIRD.glob("robotiq*/**/*.urdf")) if THIRD.is_dir() else []
robotiq_files = pytest.mark.parametrize(
    "path",
    [pytest.param(p, id=p.parent.name) for p in ROBOTIQ]
    or [pytest.param(None, marks=pytest.mark.skip(reason=f"needs {THIRD} (absent)"))],
)
G = np.array([0.4, -2.0, -9.81])  # [m/s^2], off every axis
H = 1e-6  # [rad] central-difference step


def _robotiq(path: Path, **kw) -> hm.Hand:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)  # the 2F-85's own contradiction
        return hm.Hand.from_urdf(path, package_dirs=[str(path.parent)], **kw)


def _estimator(hand, **kw) -> hm.SharedHandEstimator:
    return hm.SharedHandEstimator(hand, transmission=np.ones(hand.n), **kw)


# ---------------------------------------------------------------------- references
def _pinocchio(hand: hm.Hand, q: np.ndarray, g=G) -> tuple[np.ndarray, np.ndarray]:
    """``n^T J_full S`` at every contact (fingers in order) and ``S^T g_full``, from
    Pinocchio's full model and the hand coupling ``S``."""
    import pinocchio as pin

    model = hand.model.copy()
    model.gravity = pin.Motion(np.r_[g, 0, 0, 0])
    data = model.createData()
    qf = hand.full_configuration(q)
    pin.computeJointJacobians(model, data, qf)
    pin.updateFramePlacements(model, data)
    S = hand.coupling.S
    cols = []
    for f in hand.fingers.values():
        for c in f.contacts:
            fid = model.getFrameId(c.link)
            oMf = data.oMf[fid]
            jid = model.frames[fid].parentJoint
            J6 = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)
            p = oMf.act(np.asarray(c.point))
            Jv = J6[:3] - pin.skew(p - data.oMi[jid].translation) @ J6[3:]
            cols.append((oMf.rotation @ np.asarray(c.direction)) @ Jv @ S)
    return np.array(cols).T, S.T @ pin.computeGeneralizedGravity(model, data, qf)


def _contacts(hand: hm.Hand):
    return [c for f in hand.fingers.values() for c in f.contacts]


def _values(ref: Reference, hand: hm.Hand, q) -> dict[str, float]:
    return ref.values({**hand.locked, **dict(zip(hand.coordinate_names, q))})


def _differences(hand: hm.Hand, ref: Reference, q, g=G) -> tuple[np.ndarray, np.ndarray]:
    """The contact map by central differences of the reference's contact points (each
    projected on its normal there) and gravity by central differences of its potential
    energy: ``A[i, k] = n_k . d p_k / d q_i``, ``G_i = d V / d q_i``."""
    contacts = _contacts(hand)
    q = np.asarray(q, float)
    A = np.zeros((hand.n, len(contacts)))
    grav = np.zeros(hand.n)
    at = _values(ref, hand, q)
    for i in range(hand.n):
        dq = np.zeros(hand.n)
        dq[i] = H
        up, dn = _values(ref, hand, q + dq), _values(ref, hand, q - dq)
        for k, c in enumerate(contacts):
            n = ref.link_pose(c.link, at)[:3, :3] @ np.asarray(c.direction)
            dp = ref.point(c.link, c.point, up) - ref.point(c.link, c.point, dn)
            A[i, k] = n @ dp / (2 * H)
        grav[i] = (ref.potential(up, g) - ref.potential(dn, g)) / (2 * H)
    return A, grav


def _check_identities(hand: hm.Hand, ref: Reference, q) -> None:
    est = _estimator(hand)
    p = est.build(q, 0.0, G)
    A, grav = p.A[0], p.gravity[0]
    A_pin, g_pin = _pinocchio(hand, q)
    np.testing.assert_allclose(A, A_pin, atol=1e-12)
    np.testing.assert_allclose(grav, g_pin, atol=1e-12)
    A_fd, g_fd = _differences(hand, ref, q)
    np.testing.assert_allclose(A, A_fd, atol=1e-8)
    np.testing.assert_allclose(grav, g_fd, atol=1e-8)
    # the stack is the fingers' own reduced maps, each on its coordinates' rows
    col = 0
    for k, f in hand.fingers.items():
        own = f.reduced_jacobian(np.asarray(q)[hand.indices[k]])
        np.testing.assert_allclose(A[hand.indices[k], col : col + f.m], own, atol=1e-15)
        others = np.setdiff1d(np.arange(hand.n), hand.indices[k])
        assert not np.any(A[others, col : col + f.m])
        col += f.m


# ---------------------------------------------------------------------- the synthetic gripper
@pytest.fixture(scope="module")
def gripper() -> hm.Hand:
    return hm.Hand.from_urdf(GRIPPER)


def test_one_motor_gripper_loads_with_its_motor_shared(gripper):
    assert list(gripper.fingers) == ["left", "right"]
    assert gripper.shared == {"motor_joint": ("left", "right")}
    assert gripper.coordinate_names == ("motor_joint",) and gripper.n == 1
    assert gripper["right"].coordinate_names == ("motor_joint",)
    ref = Reference(GRIPPER)
    for q in (0.2, 0.7):  # every joint where the file's (chained) mimics put it
        got = dict(zip(gripper.robot.movable_joints, gripper.full_configuration([q])))
        want = ref.values({"motor_joint": q})
        for j, v in got.items():
            assert v == pytest.approx(want[j], abs=1e-15), j


def test_info_names_the_shared_coordinate_and_its_fingers(capsys):
    assert cli.main(["info", str(GRIPPER)]) == 0
    out = capsys.readouterr().out
    assert "shared coordinate motor_joint: moves fingers left, right" in out


def test_stacked_map_and_gravity_by_independent_routes(gripper):
    ref = Reference(GRIPPER)
    for q in ([0.15], [0.5], [0.85]):
        _check_identities(gripper, ref, q)


def test_shared_coordinates_given_per_finger_must_agree(gripper):
    np.testing.assert_array_equal(gripper.join_q({"left": [0.3], "right": [0.3]}), [0.3])
    with pytest.raises(hm.InputError, match="'motor_joint' is shared by fingers left, right"):
        gripper.join_q({"left": [0.3], "right": [0.31]})
    est = _estimator(gripper)
    a = est.build({"left": [0.3], "right": [0.3]}, 1.0)
    np.testing.assert_array_equal(a.A, est.build([0.3], 1.0).A)


def test_underdetermined_reports_what_the_torques_determine(gripper):
    est = _estimator(gripper)
    q = np.array([[0.2], [0.6]])
    lam = np.array([[0.0, 1.5, 0.0, 1.5], [0.4, 0.0, 0.0, 2.0]])  # [N], two grasps
    A = _pinocchio(gripper, q[0])[0], _pinocchio(gripper, q[1])[0]
    tau = np.array([A[s] @ lam[s] for s in range(2)])
    res = est.solve(est.build(q, tau[:, 0]))
    assert np.all(res.underdetermined) and not np.any(res.valid)
    assert not np.any(res.determined)
    np.testing.assert_allclose(res.residual, 0.0, atol=1e-12)
    # undetermined forces are NaN, as in the forces file; one solution by its name
    assert np.all(np.isnan(res.forces))
    one = res.details.nnls_forces
    assert np.all(one >= 0)
    np.testing.assert_allclose(np.einsum("ni,ni->n", np.stack([a[0] for a in A]), one), tau[:, 0])
    for s in range(2):
        a = A[s][0]  # one equation a . lambda = tau, lambda >= 0: each in [0, tau / a_k]
        assert np.all(a > 0)
        np.testing.assert_allclose(res.force_range[s, :, 0], 0.0, atol=1e-12)
        np.testing.assert_allclose(res.force_range[s, :, 1], tau[s, 0] / a, rtol=1e-9)
        assert np.all(lam[s] <= res.force_range[s, :, 1] + 1e-12)
        # minimum norm and null space: every solution is min_norm + P z
        d = res.details
        np.testing.assert_allclose(d.min_norm[s], a * tau[s, 0] / (a @ a), rtol=1e-12)
        P = d.null_projector[s]
        np.testing.assert_allclose(a @ P, 0.0, atol=1e-15)
        np.testing.assert_allclose(P @ P, P, atol=1e-14)
        assert d.rank[s] == 1 and d.null_basis(s).shape == (4, 3)
        np.testing.assert_allclose(
            d.min_norm[s] + P @ (lam[s] - d.min_norm[s]), lam[s], atol=1e-12
        )


def test_grasp_hypothesis_recovers_the_forces_exactly(gripper):
    """Pads facing each other, no force elsewhere, the object in balance: the synthetic
    torques (differences of the reference's contact points and potential energy, a
    spring on the motor) give back the grasp forces; with a load (the object's weight
    along y, gripper on its side) the two forces differ by it."""
    ref = Reference(GRIPPER)
    spring = hm.LinearSpring([0.02])  # [N m/rad]
    for load, (fl, fr) in (((0.0, 0.0, 0.0), (2.0, 2.0)), ((0.0, 0.5, 0.0), (2.0, 2.5))):
        hyp = hm.GraspHypothesis(load=load)
        est = hm.SharedHandEstimator(gripper, spring, [1.0], hypothesis=hyp)
        for q in (0.25, 0.7):
            A_fd, g_fd = _differences(gripper, ref, [q])
            lam = np.array([0.0, fl, 0.0, fr])
            f = A_fd[0] @ lam + g_fd[0] + 0.02 * q  # r f = J^T lambda + G + E, r = 1 m
            res = est.estimate([q], f, G)
            assert res.valid and not res.underdetermined, (q, load)
            np.testing.assert_allclose(res.forces, lam, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(res.details.balance, 0.0, atol=1e-8)
            assert res.details.consistent and np.all(res.determined)
            np.testing.assert_allclose(res.force_range[:, 0], res.force_range[:, 1])
        # without the hypothesis the same torques are underdetermined
        plain = est.estimate([0.7], f, G, hypothesis=None)
        assert plain.underdetermined and not plain.valid


def test_a_hypothesis_that_cannot_hold_is_flagged(gripper):
    # a pad facing the other finger's proximal phalanx: normals not opposite, so no
    # pushing pair balances the object, and the torque is left unexplained
    hyp = hm.GraspHypothesis(pads={"left": "left_distal", "right": "right_proximal"})
    est = _estimator(gripper, hypothesis=hyp)
    res = est.estimate([0.5], 0.1)
    assert not res.details.consistent and not res.valid
    with pytest.raises(hm.UnknownNameError, match="left_proximal"):
        hm.GraspHypothesis(pads={"right": "left_proximal"}).columns(gripper)
    with pytest.raises(hm.UnknownNameError, match="thumb"):
        _estimator(gripper, hypothesis=hm.GraspHypothesis(pads=["thumb"]))
    with pytest.raises(hm.ParameterError, match="load"):
        hm.GraspHypothesis(load=(0.0, np.nan, 0.0))


def test_moment_arms_on_the_hand_coordinates(gripper):
    tr = gripper.transmission(0.004)  # per finger: equal on the shared coordinate
    est = hm.SharedHandEstimator(gripper, transmission=tr)
    np.testing.assert_allclose(est.transmission.r, tr["left"].r)
    bad = hm.HandTransmission({"left": [0.004], "right": [0.005]})
    with pytest.raises(hm.ParameterError, match="'motor_joint' is shared"):
        hm.SharedHandEstimator(gripper, transmission=bad)
    with pytest.raises(hm.ParameterError, match="1 coordinates"):
        hm.SharedHandEstimator(gripper, transmission=[1.0, 2.0])
    with pytest.raises(hm.ParameterError, match="SharedHandEstimator"):
        hm.HandEstimator(gripper, None, tr)


# ---------------------------------------------------------------------- Robotiq files
def _pads(hand: hm.Hand, ref: Reference) -> dict:
    """Each finger's pad contact: on the link a fixed ``*pad*`` link hangs from, at the
    pad frame's origin, normal across the gap toward the other pad (base y)."""
    contacts = {}
    at = ref.values({})
    for name, f in hand.fingers.items():
        for link in f.phalanges:
            pad = next(
                (j for j in ref.joints.values() if j["parent"] == link and "pad" in j["child"]),
                None,
            )
            if pad is None:
                continue
            point = pad["T"][:3, 3]
            R = ref.link_pose(link, at)[:3, :3]
            side = np.sign(ref.point(link, point, at)[1])
            contacts[name] = {link: (tuple(point), tuple(R.T @ np.array([0.0, -side, 0.0])))}
    return contacts


@robotiq_files
def test_robotiq_loads_with_its_motor_shared_by_every_chain(path, capsys):
    hand = _robotiq(path)
    assert hand.coordinate_names == ("finger_joint",)
    assert hand.shared == {"finger_joint": tuple(hand.fingers)}
    # two fingers named from their links; the inner-knuckle bars (the linkage's passive
    # links, nothing below them) are not fingers
    assert list(hand.fingers) == ["left", "right"]
    assert hand.linkages == {
        "left_inner_knuckle": "left_inner_knuckle_joint",
        "right_inner_knuckle": "right_inner_knuckle_joint",
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)
        assert cli.main(["info", str(path), "--package-dir", str(path.parent)]) == 0
    assert "shared coordinate finger_joint: moves fingers" in capsys.readouterr().out


@robotiq_files
def test_robotiq_stacked_map_and_gravity_by_independent_routes(path):
    hand = _robotiq(path)
    ref = Reference(path)
    for q in ([0.1], [0.4], [0.65]):
        _check_identities(hand, ref, q)


@robotiq_files
def test_robotiq_grasp_is_recovered_under_the_hypothesis(path):
    ref = Reference(path)
    pads = _pads(_robotiq(path), ref)
    assert len(pads) == 2, pads
    hand = _robotiq(path, contacts=pads)
    hyp = hm.GraspHypothesis(pads={k: next(iter(v)) for k, v in pads.items()})
    est = _estimator(hand, hypothesis=hyp)
    cols = hyp.columns(hand)
    for q, F in ((0.2, 3.0), (0.55, 10.0)):
        A_fd, g_fd = _differences(hand, ref, [q])
        lam = np.zeros(len(est.columns))
        lam[list(cols)] = F
        res = est.estimate([q], A_fd[0] @ lam + g_fd[0], G)
        assert res.valid, q
        np.testing.assert_allclose(res.forces, lam, rtol=1e-6, atol=1e-9)
        per = est.per_finger(res.forces)
        assert sum(v.sum() for v in per.values()) == pytest.approx(2 * F)
        plain = est.estimate([q], A_fd[0] @ lam + g_fd[0], G, hypothesis=None)
        assert plain.underdetermined and not plain.valid
        assert np.all(lam <= plain.force_range[:, 1] + 1e-9)


# ---------------------------------------------------------------------- shared and own
def test_a_finger_with_shared_and_own_coordinates():
    """The right distal joint freed (its <mimic> dropped): the hand has the shared motor
    and the right finger's own distal coordinate. Gravity on the shared coordinate comes
    from every body at the hand's posture, the right distal joint included."""
    text = GRIPPER.read_text().replace(
        '<mimic joint="right_proximal_joint" multiplier="-1" offset="0"/>', ""
    )
    hand = hm.Hand.from_description(hm.description.load(text, from_string=True))
    assert hand.coordinate_names == ("motor_joint", "right_distal_joint")
    assert hand.shared == {"motor_joint": ("left", "right")}
    np.testing.assert_array_equal(hand.indices["right"], [0, 1])
    ref = Reference(text, from_string=True)
    for q in ([0.3, -0.5], [0.6, 0.2]):
        _check_identities(hand, ref, q)
    lam = np.array([0.0, 1.2, 0.0, 1.2])
    for q, holds in (([0.4, -0.4], True), ([0.4, -0.1], False)):  # pads parallel or not
        A_fd, g_fd = _differences(hand, ref, q)
        need = A_fd @ lam + g_fd  # r f - E = J^T lambda + G: the motor on the first,
        # a spring on the free distal coordinate (k = 0.05 N m/rad, its rest set to fit)
        spring = hm.LinearSpring([0.0, 0.05], [0.0, q[1] + need[1] / 0.05])
        est = hm.SharedHandEstimator(hand, spring, [1.0, 0.0], hypothesis=hm.GraspHypothesis())
        res = est.estimate(q, need[0], G)
        assert res.details.consistent == holds and res.valid == holds, q
        if holds:
            np.testing.assert_allclose(res.forces, lam, rtol=1e-6, atol=1e-9)
