"""Property-based: random small URDF trees, with random and often invalid attributes,
load or raise the library's own error, never another exception; when they load as a
finger, the reduced Jacobian agrees with central differences of the contact points."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import handmodel as hm
from handmodel.description import urdf as _urdf

# derandomized: the same examples on every run (reproducible failures, no flaky CI)
_SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# values a file may hold where a number belongs
_BAD = st.sampled_from(
    ["nan", "inf", "-inf", "abc", "", "1e308", "-1e308", "1e200", "-1", "0x1", "1 2", "1,5"]
)
_LEN = st.floats(-0.06, 0.06, allow_nan=False).map(lambda v: f"{v:.6g}")
_SIZE = st.floats(0.001, 0.05).map(lambda v: f"{v:.4g}")
_UNIT = st.sampled_from(["1 0 0"] * 8 + ["2 0 0", "0.6 0 0", "0 1 0", "0.6 0.8 0"])


@st.composite
def urdf_trees(draw, defects: bool = True) -> str:
    """A tree of 1 to 5 links below ``base`` with sane values (a serial chain, or a
    branch), then (with ``defects``) 0 to 2 defects: a bad value for one attribute, or a
    bad structure."""
    n = draw(st.integers(1 if defects else 2, 5))
    links = [
        {"name": f"l{k}", "mass": "0.01", "size": " ".join(draw(_SIZE) for _ in range(3))}
        for k in range(1, n + 1)
    ]
    joints = []
    for k in range(1, n + 1):
        chain = "base" if k == 1 else f"l{k - 1}"
        parent = draw(st.sampled_from([chain] * 8 + ["base"] + [f"l{i}" for i in range(1, k)]))
        joints.append(
            {
                "name": f"j{k}",
                "type": draw(st.sampled_from(["revolute"] * 5 + ["continuous", "fixed"])),
                "parent": parent,
                "child": f"l{k}",
                "xyz": f"{draw(_LEN)} 0.03 {draw(_LEN)}",
                "axis": draw(_UNIT),
                "lower": "-1",
                "upper": "1",
                "mimic": None,
            }
        )
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2])) if defects else 0):
        kind = draw(st.sampled_from(["link", "joint", "joint", "structure"]))
        if kind == "link":
            link = draw(st.sampled_from(links))
            link[draw(st.sampled_from(["mass", "size"]))] = draw(_BAD)
        elif kind == "joint":
            joint = draw(st.sampled_from(joints))
            key = draw(st.sampled_from(["xyz", "axis", "lower", "upper", "mimic", "type"]))
            if key == "mimic":
                joint["mimic"] = (draw(st.sampled_from(joints))["name"], draw(_BAD))
            elif key == "type":
                joint["type"] = draw(st.sampled_from(["prismatic", "floating", "bogus", ""]))
            else:
                joint[key] = draw(_BAD)
        else:
            joint = draw(st.sampled_from(joints))
            key = draw(st.sampled_from(["parent", "child", "duplicate"]))
            if key == "duplicate":
                joints.append(dict(joint))
            else:
                joint[key] = draw(
                    st.sampled_from(["base", "nowhere"] + [f"l{i}" for i in range(1, n + 1)])
                )
    return _render(links, joints)


def _render(links, joints) -> str:
    out = ['<robot name="random"><link name="base"/>']
    for lk in links:
        out.append(
            f'<link name="{lk["name"]}"><inertial><mass value="{lk["mass"]}"/>'
            '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>'
            f'<visual><geometry><box size="{lk["size"]}"/></geometry></visual></link>'
        )
    for j in joints:
        mimic = (
            ""
            if j["mimic"] is None
            else (f'<mimic joint="{j["mimic"][0]}" multiplier="{j["mimic"][1]}"/>')
        )
        out.append(
            f'<joint name="{j["name"]}" type="{j["type"]}"><parent link="{j["parent"]}"/>'
            f'<child link="{j["child"]}"/><origin xyz="{j["xyz"]}" rpy="0 0 0"/>'
            f'<axis xyz="{j["axis"]}"/><limit lower="{j["lower"]}" upper="{j["upper"]}" '
            f'effort="1" velocity="1"/>{mimic}</joint>'
        )
    return "".join(out) + "</robot>"


def _load(xml: str):
    """The description and finger of ``xml``, or ``None`` where the library refused it
    with its own error (any other exception fails the test)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            robot = _urdf.load(xml, from_string=True)
        except hm.HandModelError:
            return None, None
        try:
            return robot, hm.Finger.from_description(robot)
        except hm.HandModelError:
            return robot, None


@_SETTINGS
@given(urdf_trees())
def test_random_trees_load_or_raise_the_librarys_error(xml):
    robot, _ = _load(xml)
    if robot is not None:  # what loads is what the file says, and is finite
        assert robot.model.nq == len(robot.movable_joints)
        for j in robot.joints.values():
            assert np.all(np.isfinite(j.origin)) and np.all(np.isfinite(j.axis))
            assert abs(np.linalg.norm(j.axis) - 1) < 1e-12 or j.type == "fixed"


@_SETTINGS
@given(urdf_trees(defects=False), st.data())
def test_loaded_fingers_have_the_finite_difference_jacobian(xml, data):
    _, finger = _load(xml)
    assume(finger is not None)  # branched or non-planar trees are not fingers
    lo = np.maximum(finger.lower, -1.0)
    hi = np.minimum(finger.upper, 1.0)
    t = np.array(data.draw(st.lists(st.floats(0.1, 0.9), min_size=finger.n, max_size=finger.n)))
    q = lo + t * (hi - lo)
    h = 1e-6
    d = finger.contact_directions(q)
    fd = np.stack(
        [
            np.einsum(
                "mk,mk->m",
                d,
                (finger.contact_points(q + h * e) - finger.contact_points(q - h * e)) / (2 * h),
            )
            for e in np.eye(finger.n)
        ]
    )  # (n, m): generalised force per newton along each contact direction
    np.testing.assert_allclose(finger.reduced_jacobian(q), fd, atol=1e-7)
