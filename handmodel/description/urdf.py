"""URDF to Pinocchio: read, validate, and build a model with every joint independent.

The URDF is parsed and validated with yourdfpy, then handed to Pinocchio *without* its
mimic support (``mimic=False``): every revolute joint becomes an independent degree of
freedom, and the couplings written as ``<mimic>`` tags are kept aside as data for
:mod:`handmodel.model.coupling`. This is deliberate: Pinocchio's own mimic parser rejects real
SoftHand descriptions (a mimic visited before its master, chained mimics), and some
couplings in those files are transmissions rather than constraints.

Continuous joints are given to Pinocchio as revolute joints with wide limits, so that
every joint has exactly one configuration and one velocity coordinate.
"""

from __future__ import annotations

import io
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import UnknownNameError, URDFError

_WIDE_LIMIT = 1.0e3  # [rad] stand-in limit for continuous joints
MOVABLE_TYPES = ("revolute", "continuous")


@dataclass(frozen=True)
class Mimic:
    """One ``<mimic>`` tag: ``q[joint] = multiplier * q[master] + offset`` [rad]."""

    joint: str
    master: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class JointInfo:
    """What the URDF says of one joint.

    Attributes:
        name: Joint name.
        type: URDF joint type (``revolute``, ``continuous``, ``fixed``, ...).
        parent: Parent link.
        child: Child link.
        origin: 4x4 placement of the joint frame in the parent link frame [m].
        axis: Unit axis in the joint frame.
        lower: Lower limit [rad] (``-inf`` for continuous joints).
        upper: Upper limit [rad] (``+inf`` for continuous joints).
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float


@dataclass(frozen=True)
class RobotDescription:
    """A validated URDF and the Pinocchio model built from it.

    Attributes:
        path: The file read, or ``None`` when built from a string.
        urdf: The yourdfpy object (for geometry and anything Pinocchio drops).
        model: Pinocchio model, one coordinate per revolute/continuous joint, fixed base.
        joints: Every URDF joint by name.
        mimics: The ``<mimic>`` tags by mimicking joint.
        package_dirs: Folders searched for ``package://`` mesh paths.
        xml: The XML handed to Pinocchio.
    """

    path: Path | None
    urdf: Any  # yourdfpy.URDF (untyped)
    model: Any  # pinocchio.Model (untyped)
    joints: dict[str, JointInfo]
    mimics: dict[str, Mimic]
    package_dirs: tuple[str, ...] = ()
    xml: str = field(default="", repr=False)

    @property
    def root_link(self) -> str:
        """Name of the root link (the finger's or hand's base frame)."""
        children = {j.child for j in self.joints.values()}
        roots = [name for name in self.urdf.link_map if name not in children]
        return roots[0]

    @property
    def links(self) -> tuple[str, ...]:
        """All link names."""
        return tuple(self.urdf.link_map)

    @property
    def movable_joints(self) -> tuple[str, ...]:
        """Revolute and continuous joints, in Pinocchio's order."""
        return tuple(self.model.names[1:])

    def joint(self, name: str) -> JointInfo:
        """The joint called ``name``.

        Raises:
            UnknownNameError: No such joint; the message lists those that exist.
        """
        try:
            return self.joints[name]
        except KeyError:
            raise UnknownNameError("joint", name, self.joints) from None

    def link(self, name: str):
        """The yourdfpy link called ``name``.

        Raises:
            UnknownNameError: No such link; the message lists those that exist.
        """
        try:
            return self.urdf.link_map[name]
        except KeyError:
            raise UnknownNameError("link", name, self.urdf.link_map) from None

    def child_joints(self, link: str) -> list[JointInfo]:
        """Joints whose parent is ``link``, in file order."""
        return [j for j in self.joints.values() if j.parent == link]

    def parent_joint(self, link: str) -> JointInfo | None:
        """The joint whose child is ``link`` (``None`` for the root)."""
        for j in self.joints.values():
            if j.child == link:
                return j
        return None


def _filename_handler(package_dirs: tuple[str, ...], base: Path | None):
    def handler(fname: str) -> str:
        if fname.startswith("package://"):
            rest = fname[len("package://") :]
            for d in package_dirs:
                candidate = Path(d) / rest
                if candidate.exists():
                    return str(candidate)
            return rest
        if fname.startswith("file://"):
            return fname[len("file://") :]
        if base is not None and not os.path.isabs(fname):
            return str(base / fname)
        return fname

    return handler


def load(
    source: str | os.PathLike,
    package_dirs: tuple[str, ...] | list[str] | None = None,
    *,
    from_string: bool = False,
) -> RobotDescription:
    """Read and validate a URDF and build its Pinocchio model, all joints independent.

    Three steps: parse (the text, its XML, yourdfpy's reading of it), validate (what a
    model of revolute chains needs: links, joint types, one root, axes, limits) and
    build (the Pinocchio model).

    Args:
        source: Path to a ``.urdf`` file, or the XML itself with ``from_string=True``.
        package_dirs: Folders where ``package://NAME/...`` paths are looked up (the
            folder that *contains* ``NAME``). Only the viewer needs meshes.
        from_string: Treat ``source`` as XML text.

    Raises:
        URDFError: The file is missing, is not XML, is not a valid URDF, has a joint
            type this library does not model (prismatic, floating, planar), or
            Pinocchio cannot build it.
    """
    package_dirs = tuple(str(p) for p in (package_dirs or ()))
    path, text, label = _read(source, from_string)
    root = _parse_xml(text, label)
    _check_elements(root, label)
    urdf = _parse_urdf(text, path, package_dirs, label)
    _check_one_root(urdf, label)
    joints = {j.name: _joint_info(j, label) for j in urdf.robot.joints}
    mimics = {m.joint: m for m in map(_mimic, urdf.robot.joints) if m is not None}
    xml = _pinocchio_xml(root)
    return RobotDescription(
        path=path,
        urdf=urdf,
        model=_build_model(xml, label),
        joints=joints,
        mimics=mimics,
        package_dirs=package_dirs,
        xml=xml,
    )


# ---------------------------------------------------------------------- parse
def _read(source: str | os.PathLike, from_string: bool) -> tuple[Path | None, str, str]:
    """The file read (``None`` for a string), its text and its label for messages."""
    if from_string:
        return None, str(source), "<string>"
    path = Path(source)
    label = str(path)
    if not path.is_file():
        raise URDFError("no such file; give the path to a .urdf file", label)
    try:
        return path, path.read_text(), label
    except (OSError, UnicodeDecodeError) as e:
        raise URDFError(f"cannot read the file ({e})", label) from e


def _parse_xml(text: str, label: str):
    """The ``<robot>`` element of ``text`` (an lxml element)."""
    from lxml import etree

    try:
        root = etree.fromstring(text.encode())
    except etree.XMLSyntaxError as e:
        raise URDFError(f"not well-formed XML: {e}", label) from e
    if root.tag != "robot":
        raise URDFError(f"the root element is <{root.tag}>, a URDF needs <robot>", label)
    return root


def _parse_urdf(text: str, path: Path | None, package_dirs: tuple[str, ...], label: str):
    """yourdfpy's URDF object, validated by yourdfpy (its log silenced meanwhile)."""
    import yourdfpy

    handler = _filename_handler(package_dirs, None if path is None else path.parent)
    log = logging.getLogger("yourdfpy")
    previous = log.level
    log.setLevel(logging.CRITICAL)
    try:
        urdf = yourdfpy.URDF.load(
            io.StringIO(text) if path is None else str(path),
            build_scene_graph=False,
            load_meshes=False,
            filename_handler=handler,
        )
        ok, messages = urdf.validate(validation_fn=None), urdf.errors
    except Exception as e:  # yourdfpy raises assorted types on malformed input
        raise URDFError(f"yourdfpy cannot parse it: {e}", label) from e
    finally:
        log.setLevel(previous)
    if not ok:
        raise URDFError("invalid URDF: " + "; ".join(str(m) for m in messages), label)
    return urdf


# ---------------------------------------------------------------------- validate
def _check_elements(root, label: str) -> None:
    """Structural checks yourdfpy would only log: links exist, every joint's type is
    modelled and its parent and child links are defined."""
    link_names = [e.get("name") for e in root.findall("link")]
    if not link_names:
        raise URDFError("the file has no <link>", label)
    for e in root.findall("joint"):
        jname, jtype = e.get("name"), e.get("type")
        if jtype in ("prismatic", "floating", "planar"):
            raise URDFError(
                f"joint {jname!r} is of type {jtype!r}; only revolute, continuous and fixed "
                "joints are modelled (declare it fixed, or remove it)",
                label,
            )
        for tag in ("parent", "child"):
            el = e.find(tag)
            lk = None if el is None else el.get("link")
            if lk not in link_names:
                raise URDFError(
                    f"joint {jname!r} names {tag} link {lk!r}, which the file does not define",
                    label,
                )


def _check_one_root(urdf, label: str) -> None:
    """Exactly one link is no joint's child."""
    children = {j.child for j in urdf.robot.joints}
    roots = [lk.name for lk in urdf.robot.links if lk.name not in children]
    if len(roots) != 1:
        raise URDFError(
            f"a URDF needs exactly one root link (a link that is no joint's child); "
            f"found {len(roots)}: {roots}",
            label,
        )


def _unit_axis(j, label: str) -> np.ndarray:
    """The joint's unit axis (URDF default x); a movable joint's must not be zero."""
    axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, float)
    norm = np.linalg.norm(axis)
    if j.type in MOVABLE_TYPES and norm < 1e-12:
        raise URDFError(f"joint {j.name!r} has a zero axis", label)
    return axis / norm if norm > 0 else axis


def _limits(j, label: str) -> tuple[float, float]:
    """Lower and upper limits [rad]; infinite for continuous joints and joints without."""
    if j.type == "continuous" or j.limit is None:
        return -np.inf, np.inf
    lower, upper = float(j.limit.lower), float(j.limit.upper)
    if lower > upper:
        raise URDFError(
            f"joint {j.name!r} has lower limit {lower} above upper limit {upper}", label
        )
    return lower, upper


def _joint_info(j, label: str) -> JointInfo:
    """The :class:`JointInfo` of a yourdfpy joint, validated."""
    axis = _unit_axis(j, label)
    lower, upper = _limits(j, label)
    origin = np.eye(4) if j.origin is None else np.asarray(j.origin, float)
    return JointInfo(j.name, j.type, j.parent, j.child, origin, axis, lower, upper)


def _mimic(j) -> Mimic | None:
    """The joint's ``<mimic>`` tag, with URDF defaults (multiplier 1, offset 0)."""
    if j.mimic is None:
        return None
    mult = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
    off = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
    return Mimic(j.name, j.mimic.joint, mult, off)


# ---------------------------------------------------------------------- build
def _pinocchio_xml(root) -> str:
    """The XML for Pinocchio: continuous joints become revolute with wide limits, so
    that ``nq == nv ==`` the number of movable joints. ``root`` is edited in place."""
    from lxml import etree

    for e in root.findall("joint"):
        if e.get("type") == "continuous":
            e.set("type", "revolute")
            lim = e.find("limit")
            if lim is None:
                lim = etree.SubElement(e, "limit", effort="0", velocity="0")
            lim.set("lower", str(-_WIDE_LIMIT))
            lim.set("upper", str(_WIDE_LIMIT))
    return etree.tostring(root, encoding="unicode")


def _build_model(xml: str, label: str):
    """Pinocchio's model of ``xml``, fixed base, one coordinate per joint."""
    import pinocchio as pin

    try:
        model = pin.buildModelFromXML(xml)
    except Exception as e:  # Pinocchio raises RuntimeError/ValueError with C++ text
        raise URDFError(f"Pinocchio cannot build a model from it: {e}", label) from e
    if model.nq != model.nv:
        raise URDFError("the model has joints with more than one coordinate", label)
    return model
