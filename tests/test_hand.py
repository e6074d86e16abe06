"""Whole hands: finger search, held joints and inputs, couplings that are transmissions,
one motor for every finger, and a clear error for each bad coupling spec."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

import handmodel as hm
from handmodel.description import urdf as hm_urdf
from handmodel.estimation.hand import HandEstimator
from handmodel.model.hand import Hand, HandSpec
from handmodel.model.roles import CouplingRoles
from handmodel.terms.transmission import HandTransmission

L, D = 0.012, 0.010
SYN = 0.785
ABD = {"a": -0.2, "b": 0.3}


def _toy_hand_urdf(with_mimic: bool = True, override=None) -> str:
    """A SoftHand-style two-finger hand: a synergy joint every joint mimics, an
    abduction joint per finger, two rolling joints per finger (``*_mimic`` halves)."""

    def mimic(mult):
        return (
            f'<mimic joint="toy_synergy_joint" multiplier="{mult}" offset="0"/>'
            if with_mimic
            else ""
        )

    def joint(name, parent, child, xyz, axis, lo, hi, mult):
        mult = (override or {}).get(name, mult)
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0"/>'
            f'<axis xyz="{axis}"/><limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>'
            f"{mimic(mult)}</joint>"
        )

    def box(length):
        return (
            f"<inertial><origin xyz='{length / 2} 0 0'/><mass value='0.005'/>"
            "<inertia ixx='1e-7' ixy='0' ixz='0' iyy='1e-7' iyz='0' izz='1e-7'/></inertial>"
            f"<visual><origin xyz='{length / 2} 0 0'/><geometry>"
            f"<box size='{length} 0.01 0.01'/></geometry></visual>"
        )

    out = ['<robot name="toy">', '<link name="toy_palm">' + box(0.05) + "</link>"]
    out.append(joint("toy_synergy_joint", "toy_palm", "toy_wire", "0 0 0", "0 0 1", 0, 1, 0))
    out[-1] = out[-1].replace(mimic(0), "")
    out.append('<link name="toy_wire"/>')
    for k, (f, y) in enumerate((("a", 0.02), ("b", -0.02))):
        out.append(
            joint(f"toy_{f}_abd_joint", "toy_palm", f"toy_{f}_knuckle", f"0.05 {y} 0",
                  "0 0 1", -0.5, 0.5, ABD[f])
        )  # fmt: skip
        out.append(f'<link name="toy_{f}_knuckle"/>')
        parent, x0 = f"toy_{f}_knuckle", 0.0
        for part in ("proximal", "distal"):
            j = f"toy_{f}_{part}_joint"
            out.append(joint(j, parent, f"toy_{f}_{part}_v", f"{x0} 0 0", "0 -1 0", 0, 0.8, SYN))
            out.append(f'<link name="toy_{f}_{part}_v"/>')
            out.append(
                joint(f"{j}_mimic", f"toy_{f}_{part}_v", f"toy_{f}_{part}_link", f"{D} 0 0",
                      "0 -1 0", 0, 0.8, SYN)
            )  # fmt: skip
            out.append(f'<link name="toy_{f}_{part}_link">{box(L)}</link>')
            parent, x0 = f"toy_{f}_{part}_link", L
        out.append(
            f'<joint name="toy_{f}_tip_joint" type="fixed"><parent link="{parent}"/>'
            f'<child link="toy_{f}_tip"/><origin xyz="{L} 0 0"/></joint>'
            f'<link name="toy_{f}_tip"/>'
        )
        del k
    out.append("</robot>")
    return "\n".join(out)


@pytest.fixture(scope="module")
def robot():
    return hm_urdf.load(_toy_hand_urdf(), from_string=True)


@pytest.fixture(scope="module")
def hand(robot) -> Hand:
    return Hand.from_description(robot)


def test_fingers_found_and_held_joints_reported(hand):
    assert tuple(hand.fingers) == ("a", "b")
    assert hand.palms == ("toy_palm",)
    assert hand["a"].coordinate_names == ("toy_a_proximal_joint", "toy_a_distal_joint")
    assert hand["a"].phalanges == ("toy_a_proximal_link", "toy_a_distal_link")
    assert hand.chains["b"][0] == "toy_b_abd_joint"
    assert hand.locked == {
        "toy_synergy_joint": 0.0,
        "toy_a_abd_joint": 0.0,
        "toy_b_abd_joint": 0.0,
    }
    assert hand.inputs == {}
    assert hand.n == 4 and len(hand.coordinate_names) == 4
    # the mimic halves are rigid, the synergy multipliers are not constraints
    assert hand.split.rigid["toy_a_distal_joint_mimic"].master == "toy_a_distal_joint"
    assert hand.split.synergy["toy_b_proximal_joint"].multiplier == SYN
    np.testing.assert_allclose(hand.synergy_ratios()["a"], [SYN, SYN])


def test_held_synergy_moves_the_abduction_joints(robot):
    hand = Hand.from_description(robot, locked={"toy_synergy_joint": 0.5})
    assert hand.locked["toy_a_abd_joint"] == pytest.approx(0.5 * ABD["a"])
    assert hand.locked["toy_b_abd_joint"] == pytest.approx(0.5 * ABD["b"])
    # the fingers themselves stay free: zero coordinates, open fingers
    full = dict(zip(robot.movable_joints, hand.full_configuration(np.zeros(hand.n))))
    assert full["toy_a_proximal_joint"] == 0.0
    assert full["toy_a_abd_joint"] == pytest.approx(-0.1)


def test_inputs_rotate_the_finger_plane_only(robot, rng):
    hand = Hand.from_description(robot, inputs=["toy_a_abd_joint"])
    assert hand.inputs == {"toy_a_abd_joint": 0.0}
    assert "toy_a_abd_joint" not in hand.locked
    q = rng.uniform(0.1, 0.7, hand.n)
    moved = hand.with_inputs({"toy_a_abd_joint": 0.4})
    assert moved.inputs["toy_a_abd_joint"] == 0.4
    qa = q[hand.slices["a"]]
    p0, p1 = hand["a"].contact_points(qa), moved["a"].contact_points(qa)
    # a rotation by 0.4 rad about the abduction axis (z) through the finger base
    c, s = np.cos(0.4), np.sin(0.4)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    base = np.array([0.05, 0.02, 0.0])
    np.testing.assert_allclose(p1, (p0 - base) @ Rz.T + base, atol=1e-14)
    # generalised forces per newton of normal force do not depend on the plane's heading
    np.testing.assert_allclose(
        moved["a"].reduced_jacobian(qa), hand["a"].reduced_jacobian(qa), atol=1e-15
    )
    with pytest.raises(hm.UnknownNameError, match="inputs="):
        hand.with_inputs({"toy_b_abd_joint": 0.1})


def test_q_split_and_join(hand, rng):
    q = rng.uniform(size=(5, hand.n))
    parts = hand.split_q(q)
    assert parts["b"].shape == (5, 2)
    np.testing.assert_array_equal(hand.join_q(parts), q)
    np.testing.assert_array_equal(hand.join_q(hand.split_q(q[0])), q[0])
    with pytest.raises(hm.UnknownNameError, match="every finger"):
        hand.join_q({"a": q[0, :2]})
    with pytest.raises(hm.UnknownNameError, match="unknown finger 'c'"):
        hand.finger("c")


def test_one_tendon_moment_arms(hand):
    tr = hand.transmission(0.004)
    # a rolling joint: the tendon passes both halves, 2 rho on the half angle
    np.testing.assert_allclose(tr["a"].r, [0.008, 0.008])
    np.testing.assert_allclose(tr.r, [0.008] * 4)
    torque = tr.torque(np.array([1.0, 2.0]))
    np.testing.assert_allclose(torque["b"], [[0.008, 0.008], [0.016, 0.016]])
    # free closure along the synergy with springs K, sigma = 1 at F: r = K s / F
    K = {"a": [0.2, 0.1], "b": [0.3, 0.3]}
    syn = hand.synergy_transmission(K, closing_force=20.0)
    np.testing.assert_allclose(syn["a"].r, np.array([0.2, 0.1]) * SYN / 20.0)
    spring = hm.LinearSpring(K["a"])
    q_free = np.array([SYN, SYN])  # sigma = 1
    np.testing.assert_allclose(syn["a"].torque(20.0), spring.torque(q_free))
    with pytest.raises(hm.ParameterError, match="closing_force"):
        hand.synergy_transmission(K, closing_force=0.0)
    with pytest.raises(hm.ParameterError, match="moment_arm"):
        hand.transmission(-1.0)


def test_hand_estimator_exact_one_motor(hand, rng):
    q = rng.uniform(0.1, 0.7, hand.n)
    g = np.array([0.0, -9.81, 0.0])
    lam = {k: rng.uniform(0.1, 1.0, f.m) for k, f in hand.fingers.items()}
    tr = hand.transmission(0.004)
    A, G, qs = hand.reduced_jacobians(q), hand.gravity(q, g), hand.split_q(q)
    need = {k: A[k] @ lam[k] + G[k] for k in hand.fingers}
    f = 2.0 * max(np.max(need[k] / tr[k].r) for k in hand.fingers)
    springs = {k: hm.LinearSpring((tr[k].r * f - need[k]) / qs[k]) for k in hand.fingers}
    est = HandEstimator(hand, springs, tr)
    problems = est.build(q, f, g)
    assert set(problems) == {"a", "b"}
    result = est.solve(problems)
    for k in hand.fingers:
        np.testing.assert_allclose(result[k].forces, lam[k], rtol=1e-9)
    # the same from per-finger postures, batched
    batch = est.estimate({k: np.vstack([v, v]) for k, v in qs.items()}, [f, f], g)
    np.testing.assert_allclose(batch.forces[1], np.concatenate([lam["a"], lam["b"]]))
    assert batch.valid.shape == (2,) and batch.valid.all()


def test_hand_estimator_needs_every_finger(hand):
    with pytest.raises(hm.ParameterError, match="moment arms"):
        HandEstimator(hand, None, None)
    with pytest.raises(hm.UnknownNameError, match="transmission needs every finger"):
        HandEstimator(hand, None, HandTransmission({"a": [0.01, 0.01]}))
    with pytest.raises(hm.ParameterError, match="2 coordinates"):
        HandEstimator(hand, None, {"a": [0.01], "b": [0.01, 0.01]})


def test_no_mimic_file_with_couplings_given_separately():
    robot = hm_urdf.load(_toy_hand_urdf(with_mimic=False), from_string=True)
    # default name rules still tie the *_mimic halves; the ratios are given in Python
    ratios = {f"toy_{f}_{p}_joint": SYN for f in "ab" for p in ("proximal", "distal")}
    hand = Hand.from_description(robot, CouplingRoles(synergy=ratios))
    assert hand.n == 4
    np.testing.assert_allclose(hand.synergy_ratios()["b"], [SYN, SYN])
    ref = Hand.from_description(hm_urdf.load(_toy_hand_urdf(), from_string=True))
    q = np.array([0.1, 0.2, 0.3, 0.4])
    for k in ("a", "b"):
        qk = q[hand.slices[k]]
        np.testing.assert_allclose(
            hand[k].reduced_jacobian(qk), ref[k].reduced_jacobian(qk), atol=1e-15
        )
    # and with no rule at all every joint is free: twice the coordinates
    free = Hand.from_description(robot, CouplingRoles(rigid_rules=()))
    assert free.n == 8


def test_constraints_only_reproduces_plain_mimic_reading(robot):
    split = CouplingRoles.constraints_only().resolve(robot.movable_joints, robot.mimics)
    assert split.synergy == {} and split.synergy_joints == ()
    c = split.coupling()
    # every joint follows the synergy joint: one coordinate for the whole hand
    assert c.coordinate_names == ("toy_synergy_joint",)


def test_with_masses(hand):
    heavy = hand.with_masses({"toy_a_distal_link": 0.010})
    assert heavy["a"].masses[1] == pytest.approx(0.010)
    assert hand["a"].masses[1] == pytest.approx(0.005)
    q = np.full(hand.n, 0.3)
    g = (0.0, 0.0, -9.81)
    # only the distal phalanx changed: the change in gravity is that of a point mass
    # of 5 g at its centre of mass
    dG = heavy.gravity(q, g)["a"] - hand.gravity(q, g)["a"]
    f = hand["a"]
    _, J = f.point_jacobian(q[hand.slices["a"]], 1, [L / 2, 0, 0])
    np.testing.assert_allclose(dG, -0.005 * J[0].T @ np.asarray(g), atol=1e-15)
    with pytest.raises(hm.ParameterError, match="mass must be > 0"):
        hand.with_masses({"toy_a_distal_link": 0.0})
    with pytest.raises(hm.UnknownNameError, match="unknown link"):
        hand.with_masses({"toy_a_nail": 0.1})
    with pytest.raises(hm.ParameterError, match="no inertia to scale"):
        hand.with_masses({"toy_wire": 0.1})
    with pytest.raises(hm.ParameterError, match="6 numbers"):
        hand.with_masses({"toy_wire": 0.1}, inertia={"toy_wire": (1, 2)})


# ---------------------------------------------------------------------- bad specs
def _resolve(robot, **kw):
    return CouplingRoles(**kw).resolve(robot.movable_joints, robot.mimics)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (
            {"rigid": {"toy_a_abd_joint": "toy_b_abd_joint"}, "synergy": {"toy_a_abd_joint": 1}},
            hm.CouplingError,
            "both rigid and synergy",
        ),
        ({"rigid": {"toy_nope": "toy_a_abd_joint"}}, hm.UnknownNameError, "unknown joint"),
        (
            {"rigid": {"toy_a_abd_joint": "toy_nope"}},
            hm.UnknownNameError,
            "master of the rigid coupling",
        ),
        (
            {"rigid": {"toy_a_abd_joint": ("toy_b_abd_joint", 1.0, 0.0, 9.0)}},
            hm.CouplingError,
            "must be 'master'",
        ),
        (
            {"rigid": {"toy_a_abd_joint": "toy_a_abd_joint"}},
            hm.CouplingError,
            "to itself",
        ),
        (
            {
                "rigid": {
                    "toy_a_abd_joint": "toy_b_abd_joint",
                    "toy_b_abd_joint": "toy_a_abd_joint",
                }
            },
            hm.CouplingError,
            "cyclic",
        ),
        ({"rigid_rules": (("(", "x"),)}, hm.CouplingError, "rigid rule"),
        ({"synergy_patterns": ("[",)}, hm.CouplingError, "synergy pattern"),
        ({"synergy": {"toy_a_abd_joint": float("nan")}}, hm.CouplingError, "not finite"),
        ({"synergy": {"toy_a_abd_joint": ("toy_nope", 1.0)}}, hm.UnknownNameError, "synergy"),
        ({"synergy_joints": ("toy_nope",)}, hm.UnknownNameError, "synergy_joints"),
        ({"rigid": ["toy_a_abd_joint"]}, hm.CouplingError, "must be a mapping"),
    ],
)
def test_bad_coupling_specs(robot, kwargs, error, match):
    with pytest.raises(error, match=match):
        _resolve(robot, **kwargs)


def test_rigid_coupling_across_fingers_shares_the_coordinate(robot):
    # one master for both fingers' proximal joints: one hand coordinate, shared
    hand = Hand.from_description(robot, {"toy_b_proximal_joint": "toy_a_proximal_joint"})
    assert hand.shared == {"toy_a_proximal_joint": ("a", "b")}
    assert hand.coordinate_names == (
        "toy_a_proximal_joint",
        "toy_a_distal_joint",
        "toy_b_distal_joint",
    )
    assert hand["b"].coordinate_names == ("toy_a_proximal_joint", "toy_b_distal_joint")
    np.testing.assert_array_equal(hand.indices["b"], [0, 2])
    # per-finger balances would each claim the shared coordinate's whole torque
    with pytest.raises(hm.ParameterError, match="'toy_a_proximal_joint'.*SharedHandEstimator"):
        hm.HandEstimator(hand, None, hand.transmission(0.004))


def test_name_rule_with_zero_partner_multiplier():
    # the partner of a *_mimic half follows the synergy with multiplier 0
    robot = hm_urdf.load(_toy_hand_urdf(override={"toy_a_distal_joint": 0.0}), from_string=True)
    with pytest.raises(hm.CouplingError, match="multiplier 0"):
        _resolve(robot)


def test_hand_level_spec_errors(robot):
    with pytest.raises(hm.CouplingError, match="CouplingRoles or a mapping"):
        Hand.from_description(robot, ["toy_a_abd_joint"])
    with pytest.raises(hm.UnknownNameError, match="locked= and inputs="):
        Hand.from_description(robot, locked={"toy_nope": 0.0})
    with pytest.raises(hm.CouplingError, match="both locked and an input"):
        Hand.from_description(robot, locked={"toy_a_abd_joint": 0.0}, inputs=["toy_a_abd_joint"])
    with pytest.raises(hm.UnknownNameError, match="in tips="):
        Hand.from_description(robot, tips={"z": (0.01, 0, 0)})
    with pytest.raises(hm.FingerError, match="no finger leaves"):
        Hand.from_description(robot, palm="toy_a_knuckle")


def test_single_finger_file_is_a_one_finger_hand():
    hand = Hand.from_urdf(ROOT / "urdf" / "softhand_finger.urdf")
    assert len(hand.fingers) == 1
    (f,) = hand.fingers.values()
    assert f.n == 3 and hand.locked == {}


GRIPPER = ROOT / "urdf" / "softhand_gripper.urdf"


@pytest.mark.skipif(not GRIPPER.is_file(), reason="urdf/softhand_gripper.urdf not generated")
def test_gripper_two_fingers_one_motor(rng):
    hand = Hand.from_urdf(GRIPPER)
    assert tuple(hand.fingers) == ("left", "right")
    d = hm.softhand.DEFAULTS
    for f in hand.fingers.values():
        assert f.n == 3 and f.m == 3
        h = rng.uniform(0, np.pi / 4, 3)
        np.testing.assert_allclose(
            f.reduced_jacobian(h), hm.softhand.closed_form_jacobian(2 * h, d.L, d.D), atol=1e-14
        )
    # the fingers face each other: opposite flexion axes in the palm frame
    np.testing.assert_allclose(hand["left"].flexion_axis, -hand["right"].flexion_axis, atol=1e-12)
    tr = hand.transmission(0.004)
    assert set(tr.arms) == {"left", "right"}


def test_roles_as_plain_data_round_trip(robot):
    data = {
        "rigid": {"toy_a_abd_joint": ["toy_b_abd_joint", -1.0, 0.0]},
        "synergy": {"toy_a_proximal_joint": 0.5},
        "rigid_rules": [["(.+)_mimic", "\\1"]],
        "synergy_joints": ["toy_synergy_joint"],
    }
    roles = CouplingRoles.from_mapping(data)
    assert CouplingRoles.from_mapping(roles.to_mapping()) == roles
    split = roles.resolve(robot.movable_joints, robot.mimics)
    assert split.rigid["toy_a_abd_joint"].multiplier == -1.0
    assert split.synergy["toy_a_proximal_joint"].multiplier == 0.5
    assert split.synergy["toy_a_proximal_joint"].master == "toy_synergy_joint"
    with pytest.raises(hm.CouplingError, match="unknown couplings key 'rigidd'"):
        CouplingRoles.from_mapping({"rigidd": {}})
    with pytest.raises(hm.CouplingError, match="must be a list"):
        CouplingRoles.from_mapping({"synergy_patterns": "synergy"})
    with pytest.raises(hm.CouplingError, match="must be a table"):
        CouplingRoles.from_mapping({"rigid": [1, 2]})


@pytest.mark.skipif(not GRIPPER.is_file(), reason="urdf/softhand_gripper.urdf not generated")
def test_gripper_estimator_exact(rng):
    hand = Hand.from_urdf(GRIPPER)
    q = rng.uniform(0.1, 0.7, hand.n)
    g = np.array([0.0, 0.0, -9.81])
    tr = hand.transmission(0.004)
    lam = {k: rng.uniform(0.2, 2.0, 3) for k in hand.fingers}
    A, G, qs = hand.reduced_jacobians(q), hand.gravity(q, g), hand.split_q(q)
    need = {k: A[k] @ lam[k] + G[k] for k in hand.fingers}
    f = 2.0 * max(np.max(need[k] / tr[k].r) for k in hand.fingers)
    springs = {k: hm.LinearSpring((tr[k].r * f - need[k]) / qs[k]) for k in hand.fingers}
    for method in ("paper", "nnls"):
        est = HandEstimator(hand, springs, tr, method).estimate(q, f, g)
        for k in hand.fingers:
            np.testing.assert_allclose(est[k].forces, lam[k], rtol=1e-9)


def test_synergy_as_input_drives_its_followers(robot):
    hand = Hand.from_description(robot, inputs=["toy_synergy_joint"])
    assert "toy_synergy_joint" not in hand.locked and hand.locked["toy_a_abd_joint"] == 0.0
    moved = hand.with_inputs({"toy_synergy_joint": 0.5})
    assert moved.locked["toy_a_abd_joint"] == pytest.approx(0.5 * ABD["a"])
    assert moved.locked["toy_b_abd_joint"] == pytest.approx(0.5 * ABD["b"])
    full = dict(zip(robot.movable_joints, moved.full_configuration(np.zeros(moved.n))))
    assert full["toy_b_abd_joint"] == pytest.approx(0.15)
    assert full["toy_synergy_joint"] == 0.5


# ---------------------------------------------------------------------- the spec
def _same_hand(a: Hand, b: Hand) -> None:
    assert tuple(a.fingers) == tuple(b.fingers)
    assert a.locked == b.locked and a.inputs == b.inputs and a.palms == b.palms
    assert a.chains == b.chains and a.spec == b.spec
    np.testing.assert_array_equal(a.coupling.S, b.coupling.S)
    np.testing.assert_array_equal(a.coupling.c, b.coupling.c)
    q = np.full(a.n, 0.3)
    for k in a.fingers:
        np.testing.assert_array_equal(a[k].S, b[k].S)
        np.testing.assert_array_equal(
            a[k].contact_points(q[a.slices[k]]), b[k].contact_points(q[b.slices[k]])
        )


def test_hand_spec_is_frozen_and_normalised(robot):
    from dataclasses import FrozenInstanceError

    spec = HandSpec(inputs=["toy_a_abd_joint"], tips=np.array([0.01, 0.0, 0.0]))
    assert spec.roles == CouplingRoles() and spec.inputs == {"toy_a_abd_joint": 0.0}
    assert spec.tips == (0.01, 0.0, 0.0) and spec.contacts == {} and spec.locked == {}
    with pytest.raises(FrozenInstanceError):
        spec.inputs = {}
    rigid = {"toy_a_proximal_joint_mimic": ("toy_a_proximal_joint", 1.0, 0.0)}
    assert HandSpec(roles=rigid).roles == CouplingRoles(rigid=rigid)
    with pytest.raises(hm.CouplingError, match="CouplingRoles"):
        HandSpec(roles=3)
    hand = Hand.from_description(robot, inputs={"toy_a_abd_joint": 0.1})
    assert hand.spec == HandSpec(inputs={"toy_a_abd_joint": 0.1})


def test_with_inputs_is_a_build_of_the_replaced_spec(robot):
    from dataclasses import replace

    hand = Hand.from_description(
        robot, locked={"toy_synergy_joint": 0.2}, inputs=["toy_a_abd_joint"]
    )
    moved = hand.with_inputs({"toy_a_abd_joint": 0.4})
    built = Hand.build(robot, replace(hand.spec, inputs={"toy_a_abd_joint": 0.4}))
    _same_hand(moved, built)
    assert moved.spec.locked == {"toy_synergy_joint": 0.2}
    # and the original is untouched
    assert hand.inputs == {"toy_a_abd_joint": 0.0}


def test_with_masses_is_a_build_on_the_new_description(hand):
    from handmodel.model.inertia import with_inertias

    heavy = hand.with_masses({"toy_a_distal_link": 0.010})
    built = Hand.build(with_inertias(hand.robot, {"toy_a_distal_link": 0.010}), hand.spec)
    _same_hand(heavy, built)
    q = np.full(hand.n, 0.3)
    np.testing.assert_array_equal(heavy.gravity(q)["a"], built.gravity(q)["a"])


def test_layout_finds_each_links_finger(robot):
    layout = HandSpec().resolve(robot)
    assert tuple(layout.chains) == ("a", "b")
    assert layout.owner(robot, "toy_a_distal_link") == "a"
    assert layout.owner(robot, "toy_b_knuckle") == "b"  # moved by b's abduction joint
    assert layout.owner(robot, "toy_palm") is None
    assert layout.owner(robot, "no_such_link") is None
    assert "toy_synergy_joint" in layout.locked


def test_finger_coordinates_from_a_vector_or_a_mapping(hand, rng):
    q = rng.uniform(0.1, 0.7, hand.n)
    per = hand.finger_coordinates(q)
    for k, s in hand.slices.items():
        np.testing.assert_array_equal(per[k], q[s])
    again = hand.finger_coordinates(per)
    for k in hand.fingers:
        np.testing.assert_array_equal(again[k], per[k])
    batch = hand.finger_coordinates(np.tile(q, (4, 1)))
    assert batch["a"].shape == (4, hand["a"].n)
    with pytest.raises(hm.UnknownNameError, match="every finger"):
        hand.finger_coordinates({"a": per["a"]})
