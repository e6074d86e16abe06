"""URDF loading, coupling and finger construction: structure and every bad input."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.description.urdf import load
from handmodel.designs import softhand

LINK = '<link name="{0}"><visual><geometry><box size="0.02 0.01 0.01"/></geometry></visual></link>'


def _joint(name, parent, child, x=0.02, axis="0 0 1", jtype="revolute", mimic="", extra=""):
    return (
        f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{x} 0 0" rpy="0 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="-1" upper="2" effort="1" velocity="1"/>{mimic}{extra}</joint>'
    )


def _urdf(*joints, links=("base", "a", "b", "c")) -> str:
    body = "".join(LINK.format(lk) for lk in links) + "".join(joints)
    return f'<?xml version="1.0"?><robot name="t">{body}</robot>'


def _write(tmp_path, text, name="f.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _chain(tmp_path, mimic_b="", mimic_c="", axis_c="0 0 1", x_c=0.02, extra=()):
    text = _urdf(
        _joint("j1", "base", "a", x=0.0),
        _joint("j2", "a", "b", mimic=mimic_b),
        _joint("j3", "b", "c", axis=axis_c, x=x_c, mimic=mimic_c),
        *extra,
    )
    return _write(tmp_path, text)


# ---------------------------------------------------------------- URDF files
def test_missing_file(tmp_path):
    with pytest.raises(hm.URDFError, match="no such file") as info:
        hm.Finger.from_urdf(tmp_path / "nope.urdf")
    assert info.value.path.endswith("nope.urdf")


def test_not_xml(tmp_path):
    with pytest.raises(hm.URDFError, match="not well-formed XML"):
        hm.Finger.from_urdf(_write(tmp_path, "<robot><link name='a'></robot"))


def test_not_a_robot(tmp_path):
    with pytest.raises(hm.URDFError, match="needs <robot>"):
        hm.Finger.from_urdf(_write(tmp_path, "<sdf version='1.6'/>"))


def test_joint_with_undefined_link(tmp_path):
    text = _urdf(_joint("j1", "base", "ghost"), links=("base",))
    with pytest.raises(hm.URDFError, match="'ghost'"):
        hm.Finger.from_urdf(_write(tmp_path, text))


def test_prismatic_joint_is_rejected_by_name(tmp_path):
    text = _urdf(_joint("slider", "base", "a", jtype="prismatic"), links=("base", "a"))
    with pytest.raises(hm.URDFError, match="'slider'.*prismatic"):
        hm.Finger.from_urdf(_write(tmp_path, text))


def test_two_roots(tmp_path):
    text = _urdf(_joint("j1", "base", "a"), links=("base", "a", "stray"))
    with pytest.raises(hm.URDFError, match="exactly one root"):
        hm.Finger.from_urdf(_write(tmp_path, text))


def test_continuous_joint_has_one_coordinate(tmp_path):
    text = _urdf(
        _joint("j1", "base", "a", x=0.0, jtype="continuous"),
        _joint("j2", "a", "b"),
        links=("base", "a", "b"),
    )
    finger = hm.Finger.from_urdf(_write(tmp_path, text))
    assert finger.n == 2 and finger.model.nq == 2
    assert finger.lower[0] == -np.inf and finger.upper[0] == np.inf


# ---------------------------------------------------------------- couplings
def test_mimic_chain_is_flattened_with_composed_multipliers_and_offsets(tmp_path):
    path = _chain(
        tmp_path,
        mimic_b='<mimic joint="j1" multiplier="2.0" offset="0.1"/>',
        mimic_c='<mimic joint="j2" multiplier="-0.5" offset="0.3"/>',
    )
    finger = hm.Finger.from_urdf(path)
    assert finger.coordinate_names == ("j1",)
    q = np.array([0.7])
    q2 = 2.0 * 0.7 + 0.1
    q3 = -0.5 * q2 + 0.3
    np.testing.assert_allclose(finger.full_configuration(q), [0.7, q2, q3], atol=1e-15)
    np.testing.assert_allclose(finger.S[:, 0], [1.0, 2.0, -1.0])


def test_explicit_coupling_in_python(tmp_path):
    finger = hm.Finger.from_urdf(_chain(tmp_path), coupling={"j3": ("j2", 1.0585, 0.7235)})
    assert finger.coordinate_names == ("j1", "j2")
    np.testing.assert_allclose(
        finger.full_configuration([0.1, 0.2]), [0.1, 0.2, 1.0585 * 0.2 + 0.7235]
    )


def test_mimic_naming_unknown_joint(tmp_path):
    path = _chain(tmp_path, mimic_b='<mimic joint="j9" multiplier="1"/>')
    with pytest.raises(hm.CouplingError, match="'j9'.*valid masters: j1, j3") as info:
        hm.Finger.from_urdf(path)
    assert info.value.joint == "j2"


def test_cyclic_mimic_chain(tmp_path):
    path = _chain(
        tmp_path,
        mimic_b='<mimic joint="j3" multiplier="1"/>',
        mimic_c='<mimic joint="j2" multiplier="1"/>',
    )
    with pytest.raises(hm.CouplingError, match="cyclic mimic chain: j2 -> j3 -> j2"):
        hm.Finger.from_urdf(path)


def test_malformed_coupling_entry(tmp_path):
    with pytest.raises(hm.CouplingError, match="'j3'.*master, multiplier"):
        hm.Finger.from_urdf(_chain(tmp_path), coupling={"j3": (1.0, "j2")})


def test_coupling_on_unknown_joint(tmp_path):
    with pytest.raises(hm.CouplingError, match="'j7'"):
        hm.Finger.from_urdf(_chain(tmp_path), coupling={"j7": "j1"})


def test_ignored_mimic_becomes_a_coordinate(tmp_path):
    path = _chain(tmp_path, mimic_b='<mimic joint="j1" multiplier="1"/>')
    assert hm.Finger.from_urdf(path).n == 2
    assert hm.Finger.from_urdf(path, ignore_mimic=["j2"]).n == 3


def test_locked_joint_is_held_and_followers_follow(tmp_path):
    path = _chain(tmp_path, mimic_c='<mimic joint="j2" multiplier="2"/>')
    finger = hm.Finger.from_urdf(path, locked={"j2": 0.25})
    assert finger.coordinate_names == ("j1",)
    np.testing.assert_allclose(finger.full_configuration([0.1]), [0.1, 0.25, 0.5])


def test_coupling_value_type_validates():
    with pytest.raises(hm.CouplingError, match="shape"):
        hm.Coupling(("a", "b"), ("a",), np.ones((3, 1)), np.zeros(2))
    with pytest.raises(hm.CouplingError, match="not independent"):
        hm.Coupling(("a", "b"), ("x", "y"), np.array([[1.0, 1.0], [1.0, 1.0]]), np.zeros(2))
    c = hm.Coupling.identity(("a", "b"))
    with pytest.raises(ValueError):
        c.S[0, 0] = 2.0  # read-only


# ---------------------------------------------------------------- fingers
def test_non_planar_finger_names_the_joint(tmp_path):
    with pytest.raises(hm.PlanarityError, match="'j3'") as info:
        hm.Finger.from_urdf(_chain(tmp_path, axis_c="0 1 0"))
    assert info.value.joint == "j3"
    assert "lock" in str(info.value)


def test_zero_length_phalanx(tmp_path):
    # j3 sits on j2's axis: phalanx b has no length in the flexion plane
    with pytest.raises(hm.FingerError, match="'b'.*zero length"):
        hm.Finger.from_urdf(_chain(tmp_path, x_c=0.0))


def test_branching_model_is_not_a_finger(tmp_path):
    text = _urdf(_joint("j1", "base", "a"), _joint("j2", "base", "b"), links=("base", "a", "b"))
    with pytest.raises(hm.FingerError, match="branches at link 'base'.*Hand"):
        hm.Finger.from_urdf(_write(tmp_path, text))


def test_contact_on_unknown_link(softhand_finger):
    robot = softhand_finger.robot
    with pytest.raises(hm.ContactError, match="'palm'.*phalanges: softhand_finger_proximal"):
        hm.Finger.from_description(robot, {"palm": ((0, 0, 0), (0, 0, 1))})
    with pytest.raises(hm.ContactError, match="not a phalanx"):
        hm.Finger.from_description(robot, {"softhand_finger_tip": ((0, 0, 0), (0, 0, 1))})


def test_malformed_contacts(softhand_finger):
    robot = softhand_finger.robot
    link = softhand_finger.phalanges[0]
    with pytest.raises(hm.ContactError, match="direction is zero"):
        hm.Finger.from_description(robot, {link: ((0, 0, 0), (0, 0, 0))})
    with pytest.raises(hm.ContactError, match="point must be 3"):
        hm.Finger.from_description(robot, {link: ((0, 0), (0, 0, 1))})
    with pytest.raises(hm.ContactError, match="point_xyz, direction_xyz"):
        hm.Finger.from_description(robot, {link: 5})


def test_default_contacts_are_palmar_midpoints(softhand_finger):
    finger = softhand_finger
    p = softhand.DEFAULTS
    assert finger.phalanges == (
        "softhand_finger_proximal_link",
        "softhand_finger_middle_link",
        "softhand_finger_distal_link",
    )
    for ph, c in zip(finger.phalanx_info, finger.contacts):
        assert ph.length == pytest.approx(p.L, abs=1e-15)  # distal: to the tip link
        np.testing.assert_allclose(c.point, [p.L / 2, 0, 0], atol=1e-15)
        np.testing.assert_allclose(c.direction, [0, 0, 1], atol=1e-15)  # +z: palmar
    # at rest the finger lies along +x; phalanx i starts after i + 1 virtual links
    pts = finger.contact_points(np.zeros(3))
    expected = [(i + 1) * p.D + i * p.L + p.L / 2 for i in range(3)]
    np.testing.assert_allclose(pts[:, 0], expected, atol=1e-15)
    np.testing.assert_allclose(pts[:, 1:], 0.0, atol=1e-15)


def test_custom_contact_point_and_direction(softhand_finger):
    link = softhand_finger.phalanges[2]
    finger = hm.Finger.from_description(
        softhand_finger.robot, {link: ((0.002, 0.0, 0.007), (0.0, 0.0, 2.0))}
    )
    np.testing.assert_allclose(finger.contacts[2].direction, [0, 0, 1])
    np.testing.assert_allclose(finger.contacts[2].point, [0.002, 0, 0.007])
    np.testing.assert_allclose(finger.contacts[0].point, softhand_finger.contacts[0].point)


def test_distal_length_from_geometry_without_tip(tmp_path):
    text = _urdf(_joint("j1", "base", "a", x=0.0), links=("base", "a"))
    text = text.replace(
        '<link name="a"><visual><geometry><box size="0.02 0.01 0.01"/>',
        '<link name="a"><visual><origin xyz="0.015 0 0"/><geometry><box size="0.03 0.01 0.01"/>',
    )
    finger = hm.Finger.from_urdf(_write(tmp_path, text))
    assert finger.phalanx_info[0].length == pytest.approx(0.03)


def test_relative_angles_round_trip(softhand_finger, rng):
    q = rng.uniform(0, 0.7, size=(10, 3))
    theta = softhand_finger.relative_angles(q)
    np.testing.assert_allclose(theta, 2 * q, atol=1e-15)  # rolling joint: two halves
    np.testing.assert_allclose(softhand_finger.from_relative_angles(theta), q, atol=1e-15)


def test_relative_angles_follow_phalanx_orientations(softhand_finger, rng):
    """Independent check: the angle between consecutive phalanx frames about the axis."""
    q = rng.uniform(0, 0.7, size=3)
    _, rot, _ = softhand_finger.kinematics(q)
    axis = softhand_finger.flexion_axis
    frames = [np.eye(3), *rot[0]]
    for j in range(3):
        Rrel = frames[j].T @ frames[j + 1]
        # rotation about the axis (-y): angle from the x-z components
        local_axis = frames[j].T @ axis
        angle = np.arctan2(local_axis @ np.cross([1, 0, 0], Rrel[:, 0]), Rrel[0, 0])
        assert angle == pytest.approx(softhand_finger.relative_angles(q)[j], abs=1e-12)


def test_limits_of_coordinates(softhand_finger):
    np.testing.assert_allclose(softhand_finger.lower, 0.0)
    np.testing.assert_allclose(softhand_finger.upper, np.pi / 4)
    assert softhand_finger.within_limits([0.1, 0.2, 0.3])
    assert not softhand_finger.within_limits([0.1, 0.9, 0.3])


def test_bundled_file_is_the_generator_output():
    from pathlib import Path

    shipped = Path(__file__).resolve().parent.parent / "urdf" / "softhand_finger.urdf"
    assert shipped.read_text() == softhand.finger_urdf()


def test_load_from_string_equals_file(softhand_finger):
    robot = load(softhand.finger_urdf(), from_string=True)
    assert robot.movable_joints == softhand_finger.robot.movable_joints
    assert robot.root_link == "softhand_finger_base"
