"""URDF to MJCF: a MuJoCo body tree from a :class:`~handmodel.RobotDescription`.

The conversion keeps the URDF's frames exactly: every URDF link becomes a MuJoCo body
placed by its parent joint's origin, every revolute joint a hinge at that body's origin
about the URDF axis (so MuJoCo's joint angles are the URDF's, same sign), every
``<mimic>`` a joint equality ``q_mimic = offset + multiplier q_master``, every inertial
the same mass, centre and full inertia tensor, every primitive collision geometry the
same box, cylinder or sphere. The root link is welded to the world at the origin, so
MuJoCo's world frame is the URDF's base frame. MuJoCo refuses massless moving bodies, so a
massless link that a joint moves (the virtual link of a rolling joint) gets a token mass
``min_mass`` (default 1e-9 kg, inertia 1e-12 kg m^2 at its origin): its weight changes the
joint torques by less than 1e-9 N m on a finger of a few centimetres.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping

import numpy as np

from ...description.geometry import Shape, shapes
from ...description.urdf import RobotDescription
from ...exceptions import URDFError


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.atleast_1d(values))


def _quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    v = np.asarray(q)
    return v / np.linalg.norm(v)


def _place(el: ET.Element, T: np.ndarray) -> None:
    T = np.asarray(T, float)
    el.set("pos", _fmt(T[:3, 3]))
    el.set("quat", _fmt(_quat(T[:3, :3])))


def body_tree(
    robot: RobotDescription,
    *,
    geom_attributes: Callable[[str], Mapping[str, str]] | None = None,
    joint_attributes: Mapping[str, str] | None = None,
    min_mass: float = 1e-9,
) -> tuple[ET.Element, list[ET.Element]]:
    """The URDF as a MuJoCo ``<body>`` tree and its ``<equality>`` joint couplings.

    Args:
        robot: The loaded URDF.
        geom_attributes: ``link -> {attribute: value}`` added to that link's collision
            geoms (``contype``, ``conaffinity``, ``friction``, ...).
        joint_attributes: Added to every hinge (``damping``, ``armature``, ...).
        min_mass: Token mass [kg] of massless links that a joint moves.

    Returns:
        The root body element (the URDF root link) and one ``<joint>`` equality element
        per ``<mimic>`` tag.

    Raises:
        URDFError: A collision mesh (only boxes, cylinders and spheres are converted).
    """

    def make_body(link_name: str, parent: ET.Element | None, T=None, moving=False):
        body = ET.Element("body") if parent is None else ET.SubElement(parent, "body")
        body.set("name", link_name)
        if T is not None:
            _place(body, T)
        _add_inertial(body, robot.urdf.link_map[link_name].inertial, moving, min_mass)
        extra = dict(geom_attributes(link_name)) if geom_attributes else {}
        _add_collisions(body, robot, link_name, extra)
        for j in robot.child_joints(link_name):
            hinge = j.type in ("revolute", "continuous")
            child = make_body(j.child, body, j.origin, hinge)
            if hinge:
                child.insert(0, _hinge(j, joint_attributes or {}))
        return body

    root = make_body(robot.root_link, None)
    return root, [_mimic_equality(mimic) for mimic in robot.mimics.values()]


def _add_inertial(body: ET.Element, inertial, moving: bool, min_mass: float) -> None:
    """The link's mass, centre and full inertia tensor (in the link frame); a token mass
    ``min_mass`` [kg] for a massless link a joint moves; nothing for a fixed massless one."""
    if inertial is not None and inertial.mass is not None and inertial.mass > 0:
        el = ET.SubElement(body, "inertial")
        To = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float)
        I_link = To[:3, :3] @ np.asarray(inertial.inertia, float) @ To[:3, :3].T
        el.set("pos", _fmt(To[:3, 3]))
        el.set("mass", repr(float(inertial.mass)))
        el.set("fullinertia", _fmt([I_link[i, j] for i, j in _INERTIA_ENTRIES]))
    elif moving:
        el = ET.SubElement(body, "inertial")
        el.set("pos", "0 0 0")
        el.set("mass", repr(float(min_mass)))
        el.set("diaginertia", _fmt([1e-3 * min_mass] * 3))


#: MuJoCo's ``fullinertia`` order: Ixx, Iyy, Izz, Ixy, Ixz, Iyz.
_INERTIA_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _add_collisions(
    body: ET.Element, robot: RobotDescription, link_name: str, extra: Mapping[str, str]
) -> None:
    """One massless geom per collision shape of the link (boxes, cylinders, spheres)."""
    for k, shape in enumerate(shapes(robot, link_name, "collision")):
        g = ET.SubElement(body, "geom")
        g.set("name", f"{link_name}_collision{k}")
        _place(g, shape.transform)
        g.set("type", shape.kind)
        g.set("size", _fmt(_geom_size(robot, shape)))
        g.set("mass", "0")
        for a, v in extra.items():
            g.set(a, str(v))


def _geom_size(robot: RobotDescription, shape: Shape) -> list[float]:
    """MuJoCo's ``size`` of a primitive: half edges, (radius, half length), (radius,) [m].

    Raises:
        URDFError: The shape is a mesh.
    """
    if shape.kind == "box":
        return list(np.asarray(shape.size) / 2)
    if shape.kind == "cylinder":
        return [shape.size[0], shape.size[1] / 2]
    if shape.kind == "sphere":
        return [shape.size[0]]
    raise URDFError(
        f"link {shape.link!r} has a collision geometry that is not a box, cylinder "
        "or sphere; only primitives are converted to MuJoCo (replace the mesh by "
        "a primitive in a copy of the URDF)",
        str(robot.path) if robot.path is not None else "<string>",
    )


def _hinge(joint, attributes: Mapping[str, str]) -> ET.Element:
    """A hinge at the child body's origin about the URDF axis, limited as in the URDF."""
    h = ET.Element("joint")
    h.set("name", joint.name)
    h.set("type", "hinge")
    h.set("pos", "0 0 0")
    h.set("axis", _fmt(joint.axis))
    if np.isfinite(joint.lower) and np.isfinite(joint.upper):
        h.set("limited", "true")
        h.set("range", _fmt([joint.lower, joint.upper]))
    for a, v in attributes.items():
        h.set(a, str(v))
    return h


def _mimic_equality(mimic) -> ET.Element:
    """The joint equality ``q_mimic = offset + multiplier q_master``."""
    e = ET.Element("joint")
    e.set("name", f"{mimic.joint}_equality")
    e.set("joint1", mimic.joint)
    e.set("joint2", mimic.master)
    e.set("polycoef", _fmt([mimic.offset, mimic.multiplier, 0, 0, 0]))
    return e


def object_geometry(o) -> dict[str, str]:
    """MuJoCo's ``type``, ``size`` and ``quat`` of a
    :class:`~handmodel.sim.mujoco.objects.GraspObject`'s geom: a cylinder's axis (MuJoCo's
    z) turned onto y, a box's half edges turned by its angle about y."""
    if o.shape == "sphere":
        return {"type": "sphere", "size": _fmt([o.radius])}
    if o.shape == "box":
        sx, sz = o.size
        half = o.angle / 2
        return {
            "type": "box",
            "size": _fmt([sx / 2, o.length / 2, sz / 2]),
            "quat": _fmt([math.cos(half), 0.0, math.sin(half), 0.0]),
        }
    return {
        "type": "cylinder",
        "size": _fmt([o.radius, o.length / 2]),
        "quat": _fmt([math.sqrt(0.5), math.sqrt(0.5), 0, 0]),
    }


def to_string(el: ET.Element) -> str:
    """Indented XML text."""
    ET.indent(el, space="  ")
    return ET.tostring(el, encoding="unicode")
