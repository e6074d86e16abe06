"""Coupled fingers (fewer coordinates than phalanges): what the torques determine.

The fingers are written here: three phalanges in a plane, joints about ``-y``, the
couplings as ``<mimic>`` tags. The torques of a known normal force come from an
independent computation: this file's own forward kinematics of the chain (the mimic
composition read from the tags written here) and central finite differences of the
contact point.
"""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import urdf as hm_urdf
from handmodel.estimation import ResultantDetails

LENGTHS = (0.04, 0.03, 0.025)
H = 1e-6  # finite-difference step [rad]


def _box(length: float) -> str:
    geo = (
        f"<origin xyz='{length / 2} 0 0'/><geometry><box size='{length} 0.015 0.012'/></geometry>"
    )
    return (
        "<inertial><mass value='0.01'/>"
        "<inertia ixx='1e-7' ixy='0' ixz='0' iyy='1e-7' iyz='0' izz='1e-7'/></inertial>"
        f"<visual>{geo}</visual><collision>{geo}</collision>"
    )


def _finger_xml(prefix: str, mimic: dict[int, tuple[int, float]], x0: float = 0.0) -> str:
    """Joints/links of one finger below link ``palm``; ``mimic[i] = (master, mult)``."""
    out, parent, x = [], "palm", x0
    for i, length in enumerate(LENGTHS):
        tag = ""
        if i in mimic:
            master, mult = mimic[i]
            tag = f'<mimic joint="{prefix}j{master + 1}" multiplier="{mult}" offset="0"/>'
        out.append(
            f'<joint name="{prefix}j{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{prefix}p{i + 1}"/><origin xyz="{x} 0 0"/><axis xyz="0 -1 0"/>'
            f'<limit lower="0" upper="1.5" effort="1" velocity="1"/>{tag}</joint>'
            f'<link name="{prefix}p{i + 1}">{_box(length)}</link>'
        )
        parent, x = f"{prefix}p{i + 1}", length
    out.append(
        f'<joint name="{prefix}tip_joint" type="fixed"><parent link="{parent}"/>'
        f'<child link="{prefix}tip"/><origin xyz="{LENGTHS[-1]} 0 0"/></joint>'
        f'<link name="{prefix}tip"/>'
    )
    return "".join(out)


def _urdf(mimic) -> str:
    body = f'<link name="palm">{_box(0.01)}</link>{_finger_xml("", mimic)}'
    return f'<robot name="coupled">{body}</robot>'


#: One coordinate drives the three phalanges (joints 2 and 3 mimic joint 1).
ONE = {1: (0, 1.0), 2: (0, 0.8)}
#: Two coordinates: joint 3 mimics joint 2.
TWO = {2: (1, 0.8)}


def _full(q, mimic) -> np.ndarray:
    """The three joint angles from the coordinates: the mimic composition, by hand."""
    masters = [i for i in range(3) if i not in mimic]
    full = np.zeros(3)
    for i, c in zip(masters, q):
        full[i] = c
    for i, (master, mult) in mimic.items():
        full[i] = mult * full[master]
    return full


def _rot(angle: float) -> np.ndarray:
    """Rotation by ``angle`` about ``-y``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _point(full, k: int, s: float) -> np.ndarray:
    """Point ``s`` [m] along phalanx ``k`` (its link x axis) in the base frame [m]."""
    p, R = np.zeros(3), np.eye(3)
    for i in range(k + 1):
        R = R @ _rot(full[i])
        if i < k:
            p = p + R @ np.array([LENGTHS[i], 0.0, 0.0])
    return p + R @ np.array([s, 0.0, 0.0])


def _load(q, mimic, k: int, s: float, F: float):
    """Torques [N m] of a normal force F [N] at ``s`` on phalanx ``k``, and its frame."""
    full = _full(q, mimic)
    R = np.eye(3)
    for i in range(k + 1):
        R = R @ _rot(full[i])
    point = _point(full, k, s)
    dp = []
    for j in range(len(q)):
        e = np.zeros(len(q))
        e[j] = H
        dp.append(
            (_point(_full(q + e, mimic), k, s) - _point(_full(q - e, mimic), k, s)) / (2 * H)
        )
    normal = R @ np.array([0.0, 0.0, 1.0])  # the palm side: where closing moves the point
    if normal @ dp[0] + normal @ dp[-1] < 0:
        normal = -normal
    tau = np.array([F * normal @ d for d in dp])
    return tau, point, normal


def _estimator(finger, tau, method="resultant", **kw):
    """No springs, no gravity: ``tau = r f`` with ``f = 1 N``, so ``r = tau``."""
    return hm.ContactEstimator(finger, None, tau, method=method, **kw)


@pytest.fixture(scope="module")
def one():
    return hm.Finger.from_description(hm_urdf.load(_urdf(ONE), from_string=True))


@pytest.fixture(scope="module")
def two():
    return hm.Finger.from_description(hm_urdf.load(_urdf(TWO), from_string=True))


def test_generated_fingers_are_coupled(one, two):
    assert (one.n, one.m) == (1, 3) and (two.n, two.m) == (2, 3)


@pytest.mark.parametrize(
    ("q", "k", "frac", "F"),
    [((0.4, 0.6), 1, 0.3, 0.7), ((0.4, 0.6), 2, 0.8, 1.3), ((0.2, 0.9), 2, 0.45, 0.25)],
)
def test_two_coordinates_locate_a_single_force_exactly(two, q, k, frac, F):
    q = np.array(q)
    tau, point, normal = _load(q, TWO, k, frac * LENGTHS[k], F)
    est = _estimator(two, tau).estimate(q, 1.0)
    d = est.details
    assert isinstance(d, ResultantDetails)
    assert d.located and d.explained
    assert d.phalanx == k
    np.testing.assert_allclose(d.magnitude, F, rtol=1e-7)
    np.testing.assert_allclose(d.direction, normal, atol=1e-12)
    # the line of action: the reported point is the true one, on the phalanx
    np.testing.assert_allclose(d.point, point, atol=1e-9)
    np.testing.assert_allclose(d.position, frac * LENGTHS[k], atol=1e-9)
    np.testing.assert_allclose(d.vector, F * normal, rtol=1e-7)
    # per-phalanx forces: the resultant on its phalanx, flagged as not determined
    expected = np.zeros(3)
    expected[k] = F
    np.testing.assert_allclose(est.forces, expected, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(est.points[k], point, atol=1e-9)
    assert est.underdetermined and not est.valid
    assert est.residual_norm < 1e-9 * np.linalg.norm(tau)


def test_force_on_a_phalanx_that_moves_one_coordinate_is_not_located(two):
    """On the proximal phalanx only joint 1 turns: any point of it (with the matching
    magnitude) gives the same torques, so the line of action is not determined."""
    q = np.array([0.4, 0.6])
    tau, _, _ = _load(q, TWO, 0, 0.6 * LENGTHS[0], 0.9)
    d = _estimator(two, tau).estimate(q, 1.0).details
    assert not d.located
    assert d.explained  # a single force does explain the torques
    assert d.residual_norm < 1e-9 * np.linalg.norm(tau)


@pytest.mark.parametrize(("k", "frac"), [(0, 0.5), (1, 0.5), (2, 0.5), (2, 0.2)])
def test_one_coordinate_states_the_magnitude_at_a_given_line(one, k, frac):
    q = np.array([0.5])
    F = 0.8
    tau, point, _ = _load(q, ONE, k, frac * LENGTHS[k], F)
    link = one.phalanges[k]
    est = _estimator(one, tau, resultant_at=link).estimate(q, 1.0)
    d = est.details
    assert d.phalanx == k and not d.located and d.explained
    assert est.underdetermined and not est.valid
    # the magnitude at the stated line (the phalanx's contact point) explains the torque
    _, arm_point, _ = _load(q, ONE, k, 0.5 * LENGTHS[k], 1.0)
    np.testing.assert_allclose(d.point, arm_point, atol=1e-12)
    arm = _load(q, ONE, k, 0.5 * LENGTHS[k], 1.0)[0][0]
    np.testing.assert_allclose(d.magnitude * arm, tau[0], rtol=1e-7)
    if frac == 0.5:  # the true force on the stated line: recovered exactly
        np.testing.assert_allclose(d.magnitude, F, rtol=1e-7)
        np.testing.assert_allclose(d.point, point, atol=1e-12)


def test_one_coordinate_default_line_is_the_distal_phalanx(one):
    q = np.array([0.5])
    tau, _, _ = _load(q, ONE, 2, 0.5 * LENGTHS[2], 0.8)
    d = _estimator(one, tau).estimate(q, 1.0).details
    assert d.phalanx == 2
    np.testing.assert_allclose(d.magnitude, 0.8, rtol=1e-7)


def test_opening_torque_is_no_contact(one):
    q = np.array([0.5])
    tau, _, _ = _load(q, ONE, 2, 0.5 * LENGTHS[2], -0.8)  # pulls: no pushing contact
    est = _estimator(one, tau).estimate(q, 1.0)
    assert est.details.magnitude == 0 and not est.details.explained
    assert np.all(est.forces == 0) and est.clipped[2]
    np.testing.assert_allclose(est.residual, -est.tau, atol=1e-15)


def test_unknown_resultant_phalanx_is_named(one):
    with pytest.raises(hm.UnknownNameError, match="resultant_at"):
        _estimator(one, [0.01], resultant_at="nope").estimate(np.array([0.5]), 1.0)


def test_batch_matches_single_samples(two, rng):
    qs = rng.uniform(0.2, 1.0, size=(5, 2))
    taus = np.array([_load(q, TWO, 2, 0.6 * LENGTHS[2], 0.5)[0] for q in qs])
    est = hm.ContactEstimator(two, None, [1.0, 1.0], method="resultant")
    problem = est.build(qs, 1.0)
    import dataclasses

    batch = est.solve(dataclasses.replace(problem, tau=taus))
    for s in range(5):
        single = _estimator(two, taus[s]).estimate(qs[s], 1.0)
        np.testing.assert_allclose(batch.details.magnitude[s], single.details.magnitude)
        np.testing.assert_allclose(batch.details.point[s], single.details.point)
    np.testing.assert_allclose(batch.details.magnitude, 0.5, rtol=1e-7)


def test_paper_method_flags_coupled_fingers(one):
    q = np.array([0.5])
    tau, _, _ = _load(q, ONE, 2, 0.5 * LENGTHS[2], 0.8)
    est = _estimator(one, tau, method="paper").estimate(q, 1.0)
    assert est.underdetermined and est.ill_conditioned and not est.valid


def test_square_finger_is_not_underdetermined(softhand_finger):
    from handmodel.designs import softhand

    est = hm.ContactEstimator(softhand_finger, None, softhand.DEFAULTS.r)
    res = est.estimate(np.full((2, 3), 0.3), 5.0)
    assert not np.any(res.underdetermined)


# ---------------------------------------------------------------------- whole hand
def _hand_urdf() -> str:
    coupled = _finger_xml("a_", {1: (0, 1.0), 2: (0, 0.8)}, x0=0.01)
    plain = _finger_xml("b_", {}, x0=0.01).replace(
        '<origin xyz="0.01 0 0"/>', '<origin xyz="0.01 0.03 0"/>', 1
    )
    return f'<robot name="h"><link name="palm">{_box(0.01)}</link>{coupled}{plain}</robot>'


def test_hand_estimator_reports_the_coupled_finger_resultant():
    hand = hm.Hand.from_description(hm_urdf.load(_hand_urdf(), from_string=True))
    fingers = {f.phalanges[0]: k for k, f in hand.fingers.items()}
    a, b = fingers["a_p1"], fingers["b_p1"]
    assert (hand.fingers[a].n, hand.fingers[b].n) == (1, 3)
    q = {a: np.array([0.5]), b: np.array([0.3, 0.4, 0.5])}
    tau_a, _, _ = _load(q[a], ONE, 2, 0.5 * LENGTHS[2], 0.6)
    lam_b = np.array([0.2, 0.0, 0.4])
    A_b = hand.fingers[b].reduced_jacobian(q[b])
    est = hm.HandEstimator(hand, None, {a: tau_a, b: A_b @ lam_b}).estimate(q, 1.0)
    assert est.underdetermined == (a,)
    assert est[a].method == "resultant" and est[b].method == "paper"
    np.testing.assert_allclose(est[a].details.magnitude, 0.6, rtol=1e-7)
    np.testing.assert_allclose(est[b].forces, lam_b, atol=1e-9)
    assert est[b].valid and not est[a].valid
    keep = hm.HandEstimator(hand, None, {a: tau_a, b: A_b @ lam_b}, underdetermined=None)
    assert keep.estimate(q, 1.0)[a].method == "paper"
