"""A URDF is checked before Pinocchio sees it: tree, sizes, every number, encodings."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

import handmodel as hm
from handmodel.description import urdf as _urdf
from handmodel.description.limits import MAX_DEPTH, MAX_JOINTS, MAX_LINKS, URDFLimits

_INERTIA = '<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>'


def _link(name: str, mass: str = "0.01", geometry: str = '<box size="0.01 0.01 0.03"/>') -> str:
    return (
        f'<link name="{name}"><inertial><mass value="{mass}"/>{_INERTIA}</inertial>'
        f"<visual><geometry>{geometry}</geometry></visual></link>"
    )


def _joint(name, parent, child, *, type_="revolute", xyz="0 0 0.03", axis="1 0 0",
           lower="-1", upper="1", extra="") -> str:  # fmt: skip
    return (
        f'<joint name="{name}" type="{type_}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>'
        f'<limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/>{extra}</joint>'
    )


def finger_xml(**over) -> str:
    """A 3-phalanx planar finger; ``over`` replaces one piece: ``mass1``, ``geometry2``,
    ``j1`` (a dict of _joint keywords), ``extra_links``, ``extra_joints``."""
    links = [_link("base", geometry='<box size="0.02 0.02 0.01"/>')]
    for k in (1, 2, 3):
        kw = {}
        if f"mass{k}" in over:
            kw["mass"] = over[f"mass{k}"]
        if f"geometry{k}" in over:
            kw["geometry"] = over[f"geometry{k}"]
        links.append(_link(f"l{k}", **kw))
    joints = [
        _joint(f"j{k}", "base" if k == 1 else f"l{k - 1}", f"l{k}", **over.get(f"j{k}", {}))
        for k in (1, 2, 3)
    ]
    body = "".join(links) + over.get("extra_links", "") + "".join(joints)
    return f'<robot name="f">{body}{over.get("extra_joints", "")}</robot>'


def load(text, **kw):
    return _urdf.load(text, from_string=True, **kw)


def test_the_valid_finger_loads_and_estimates():  # positive control of every case below
    f = hm.Finger.from_description(load(finger_xml()))
    assert f.n == 3 and f.m == 3


# ---------------------------------------------------------------------- tree
def test_a_link_with_two_parents_is_named():
    xml = finger_xml(extra_joints=_joint("jx", "base", "l2"))
    with pytest.raises(hm.URDFError, match=r"link 'l2' has two parents: joint 'j2'.*'jx'"):
        load(xml)


def test_a_cycle_detached_from_the_root_is_named():
    xml = finger_xml(
        extra_links=_link("a") + _link("b"),
        extra_joints=_joint("ja", "a", "b") + _joint("jb", "b", "a"),
    )
    with pytest.raises(hm.URDFError, match=r"joints 'j[ab]', 'j[ab]' form a cycle"):
        load(xml)


def test_a_joint_from_a_link_to_itself_is_named():
    with pytest.raises(hm.URDFError, match="'jx' has link 'l3' as both parent and child"):
        load(finger_xml(extra_joints=_joint("jx", "l3", "l3")))


_CLI = "import sys; from handmodel.cli import main; sys.exit(main(sys.argv[1:]))"

_CYCLES = {
    "below_root": _link("base") + _link("l1") + _link("l2")
    + _joint("j1", "base", "l1") + _joint("j2", "l1", "l2") + _joint("j3", "l2", "l1"),
    "back_edge_first": _link("base") + _link("l1") + _link("l2")
    + _joint("j3", "l2", "l1") + _joint("j1", "base", "l1") + _joint("j2", "l1", "l2"),
    "no_root": _link("l1") + _link("l2") + _joint("j1", "l1", "l2") + _joint("j2", "l2", "l1"),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(_CYCLES))
def test_cycles_are_errors_not_crashes(tmp_path, name):
    """In a child process: a crash inside Pinocchio would kill it (SIGSEGV), not raise."""
    path = tmp_path / "cycle.urdf"
    path.write_text(f'<robot name="c">{_CYCLES[name]}</robot>')
    code = textwrap.dedent(f"""
        import handmodel as hm
        for load in (hm.Finger.from_urdf, hm.Hand.from_urdf):
            try:
                load({str(path)!r})
            except hm.URDFError as e:
                print("URDFError:", e)
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.count("URDFError:") == 2, run.stdout
    assert "two parents" in run.stdout or "cycle" in run.stdout or "root" in run.stdout
    cli = subprocess.run(
        [sys.executable, "-c", _CLI, "info", str(path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    # an error exit with one line (a signal would make the return code negative)
    assert cli.returncode > 0 and "Traceback" not in cli.stderr, cli.stderr[-2000:]
    assert "cycle.urdf: " in cli.stderr


# ---------------------------------------------------------------------- limits
def _fixed_chain(n_fixed: int) -> str:
    """``n_fixed`` fixed joints, then a 2-joint finger."""
    links = [_link(f"f{i}") for i in range(n_fixed + 1)] + [_link("p1"), _link("p2")]
    joints = [_joint(f"fj{i}", f"f{i}", f"f{i + 1}", type_="fixed") for i in range(n_fixed)]
    joints += [_joint("q1", f"f{n_fixed}", "p1"), _joint("q2", "p1", "p2")]
    return '<robot name="long">' + "".join(links) + "".join(joints) + "</robot>"


def test_limits_are_documented_defaults():
    lim = URDFLimits()
    assert (lim.max_links, lim.max_joints, lim.max_depth) == (MAX_LINKS, MAX_JOINTS, MAX_DEPTH)
    with pytest.raises(hm.ParameterError, match="max_joints"):
        URDFLimits(max_joints=0)
    with pytest.raises(hm.ParameterError, match="max_length"):
        URDFLimits(max_length=float("nan"))


def test_2000_fixed_joints_are_refused_by_default_and_load_when_allowed():
    xml = _fixed_chain(2000)
    with pytest.raises(hm.URDFError, match=r"2003 links, more than the limit of 512.*max_links"):
        load(xml)
    big = URDFLimits(max_links=3000, max_joints=3000, max_depth=3000, max_bytes=10**8)
    finger = hm.Finger.from_description(load(xml, limits=big))  # no RecursionError
    assert finger.coordinate_names == ("q1", "q2")


def test_depth_joints_and_size_limits_name_the_bound(tmp_path):
    xml = _fixed_chain(70)  # 73 links: under the count limits, over the depth one
    with pytest.raises(hm.URDFError, match=r"deeper than the limit of 64.*max_depth"):
        load(xml)
    with pytest.raises(hm.URDFError, match=r"3 joints, more than the limit of 2;.*max_joints"):
        load(finger_xml(), limits=URDFLimits(max_joints=2))  # 3 joints
    path = tmp_path / "f.urdf"
    path.write_text(finger_xml())
    with pytest.raises(hm.URDFError, match=r"bytes, more than the limit of 100\b.*max_bytes"):
        _urdf.load(path, limits=URDFLimits(max_bytes=100))
    assert _urdf.load(path).model.nq == 3


# ---------------------------------------------------------------------- numbers
_BAD = [
    # (what is overridden, value, pattern naming element and attribute)
    (
        {"geometry2": '<box size=""/>'},
        r"link 'l2' <visual> number 1 <box size=''>: size must be 3",
    ),
    ({"geometry2": '<box size="0.01 0.02"/>'}, r"link 'l2'.*<box size='0.01 0.02'>.*3 finite"),
    ({"geometry1": '<box size="0.01 -0.02 0.1"/>'}, r"link 'l1'.*<box size=.*not be negative"),
    ({"geometry1": '<cylinder radius="nan" length="1"/>'}, r"link 'l1'.*<cylinder radius='nan'>"),
    ({"geometry1": '<cylinder radius="0.1"/>'}, r"link 'l1'.*<cylinder> has no length"),
    ({"geometry3": '<sphere radius="inf"/>'}, r"link 'l3'.*<sphere radius='inf'>"),
    ({"geometry3": '<mesh filename="a.stl" scale="1 1"/>'}, r"link 'l3'.*<mesh scale='1 1'>"),
    ({"mass2": "nan"}, r"link 'l2' <inertial> <mass value='nan'>"),
    ({"mass2": "inf"}, r"link 'l2' <inertial> <mass value='inf'>"),
    ({"mass2": "-1"}, r"link 'l2' <inertial> <mass value='-1'>: value must not be negative"),
    ({"mass2": "abc"}, r"link 'l2' <inertial> <mass value='abc'>"),
    ({"j1": {"axis": "nan 0 0"}}, r"joint 'j1' <axis xyz='nan 0 0'>"),
    ({"j2": {"axis": "inf 0 0"}}, r"joint 'j2' <axis xyz='inf 0 0'>"),
    ({"j2": {"axis": "1e200 1e200 0"}}, r"joint 'j2' <axis xyz='1e200 1e200 0'>: .*overflows"),
    ({"j2": {"axis": "1 0"}}, r"joint 'j2' <axis xyz='1 0'>: xyz must be 3"),
    ({"j1": {"xyz": "1e308 0 0"}}, r"joint 'j1' <origin xyz='1e308 0 0'>: beyond .*max_length"),
    ({"j1": {"xyz": "nan 0 0"}}, r"joint 'j1' <origin xyz='nan 0 0'>"),
    ({"j3": {"xyz": "0 0 inf"}}, r"joint 'j3' <origin xyz='0 0 inf'>"),
    ({"j1": {"lower": "nan"}}, r"joint 'j1' <limit lower='nan'>"),
    ({"j1": {"upper": "inf"}}, r"joint 'j1' <limit upper='inf'>"),
    ({"j3": {"upper": "-inf"}}, r"joint 'j3' <limit upper='-inf'>"),
    ({"j2": {"extra": '<mimic joint="j1" multiplier="nan"/>'}}, r"joint 'j2' <mimic multiplier="),
    ({"j2": {"extra": '<mimic joint="j1" offset="inf"/>'}}, r"joint 'j2' <mimic offset='inf'>"),
    ({"j2": {"extra": '<dynamics damping="nan"/>'}}, r"joint 'j2' <dynamics damping='nan'>"),
    ({"extra_links": _link("l1")}, r"two <link> elements are named 'l1'"),
    ({"extra_joints": _joint("j1", "l3", "l1")}, r"two <joint> elements are named 'j1'"),
]


@pytest.mark.parametrize(("over", "pattern"), _BAD, ids=[p for _, p in _BAD])
def test_each_defect_is_a_urdf_error_naming_element_and_attribute(over, pattern):
    with pytest.raises(hm.URDFError, match=pattern) as info:
        load(finger_xml(**over))
    assert "valid URDF model" not in str(info.value)  # not Pinocchio's catch-all


def test_a_negative_mass_no_longer_reaches_the_estimate():
    """Before the check, mass -1 gave 2.9e62 N with valid=True; the model is refused."""
    with pytest.raises(hm.URDFError, match="must not be negative"):
        load(finger_xml(mass2="-1"))
    good = hm.Finger.from_description(load(finger_xml(mass2="0.01")))
    est = hm.ContactEstimator(good, elastic=hm.LinearSpring([0.1] * 3), transmission=[0.01] * 3)
    res = est.estimate(np.full(3, 0.3), f=2.0, g=(0, 0, -9.81))
    assert np.all(np.abs(res.forces) < 1e3)


# ---------------------------------------------------------------------- encodings
@pytest.mark.parametrize("encoding", ["ISO-8859-1", "UTF-16", "UTF-8"])
def test_declared_encodings_load(tmp_path, encoding):
    xml = finger_xml().replace('name="f"', 'name="f\u00e9"')
    path = tmp_path / "f.urdf"
    path.write_bytes(f'<?xml version="1.0" encoding="{encoding}"?>\n{xml}'.encode(encoding))
    robot = _urdf.load(path)
    assert robot.urdf.robot.name == "f\u00e9"
    assert robot.model.nq == 3
    # a string with its declaration (already decoded text) loads too
    assert load(f'<?xml version="1.0" encoding="{encoding}"?>\n{xml}').model.nq == 3


def test_undecodable_bytes_name_the_file(tmp_path):
    path = tmp_path / "f.urdf"
    path.write_bytes(finger_xml().replace('name="f"', 'name="f\xe9"').encode("latin-1"))
    with pytest.raises(hm.URDFError, match=str(path).replace("/", ".") + ".*XML"):
        _urdf.load(path)
