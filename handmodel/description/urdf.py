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
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import UnknownNameError, URDFError
from . import _paths, _validate
from . import xacro as _xacro
from .limits import URDFLimits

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
        allow_paths: Further folders mesh files may be read from (besides the URDF's
            folder and ``package_dirs``), see :func:`load`.
    """

    path: Path | None
    urdf: Any  # yourdfpy.URDF (untyped)
    model: Any  # pinocchio.Model (untyped)
    joints: dict[str, JointInfo]
    mimics: dict[str, Mimic]
    package_dirs: tuple[str, ...] = ()
    xml: str = field(default="", repr=False)
    allow_paths: tuple[str, ...] = ()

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

    @cached_property
    def _children(self) -> dict[str, list[JointInfo]]:
        out: dict[str, list[JointInfo]] = {}
        for j in self.joints.values():
            out.setdefault(j.parent, []).append(j)
        return out

    def child_joints(self, link: str) -> list[JointInfo]:
        """Joints whose parent is ``link``, in file order."""
        return list(self._children.get(link, ()))

    def parent_joint(self, link: str) -> JointInfo | None:
        """The joint whose child is ``link`` (``None`` for the root)."""
        for j in self.joints.values():
            if j.child == link:
                return j
        return None


def _filename_handler(
    package_dirs: tuple[str, ...], base: Path | None, allow_paths: tuple[str, ...] = ()
):
    """yourdfpy's filename handler: :func:`._paths.resolve`, with ``""`` (no file) for a
    path it refuses (yourdfpy only reads meshes when asked to; this library never asks)."""

    def handler(fname: str) -> str:
        try:
            return str(_paths.resolve(fname, base, package_dirs, allow_paths))
        except URDFError:
            return ""

    return handler


def load(
    source: str | os.PathLike,
    package_dirs: Sequence[str | os.PathLike] | None = None,
    *,
    from_string: bool = False,
    allow_paths: Sequence[str | os.PathLike] = (),
    limits: URDFLimits | None = None,
    xacro_args: Mapping[str, object] | None = None,
) -> RobotDescription:
    """Read and validate a URDF and build its Pinocchio model, all joints independent.

    Three steps: parse (the bytes, their XML in the encoding it declares, yourdfpy's
    reading of it), validate (sizes within ``limits``; unique names; a tree: one parent
    per link, one root, no cycle; every number finite and in range; what a model of
    revolute chains needs: joint types, axes, limits) and build (the Pinocchio model).
    Pinocchio only ever sees a file that passed every check.

    Mesh files are read (by the viewer, or to measure a phalanx) only from inside the
    URDF's folder, the ``package_dirs`` and the ``allow_paths`` (symbolic links
    followed); any other path is refused with an error naming the link and the path.

    Args:
        source: Path to a ``.urdf`` file, a ``.xacro`` file (expanded first, see
            :mod:`handmodel.description.xacro`; extra ``xacro``), or the XML itself with
            ``from_string=True``.
        package_dirs: Folders where ``package://NAME/...`` paths (and a xacro file's
            ``$(find NAME)``) are looked up (the folder that *contains* ``NAME``);
            without a match, ``NAME/...`` in the URDF's folder. Only the viewer needs
            meshes.
        from_string: Treat ``source`` as XML text (``str`` or ``bytes``).
        allow_paths: Further folders mesh paths may point into (``["/"]`` trusts every
            path of the file).
        limits: Bounds on size, links, joints, depth and magnitudes; default
            :class:`~handmodel.description.limits.URDFLimits` ().
        xacro_args: ``{name: value}`` for a xacro file's ``<xacro:arg>``s; only with a
            ``.xacro`` file.

    Raises:
        URDFError: The file is missing, too large, is not XML, is not a valid URDF (the
            message names the element and attribute at fault), has a joint type this
            library does not model (prismatic, floating, planar), or Pinocchio cannot
            build it; a xacro file cannot be expanded, or ``xacro_args`` are given for a
            file that is not xacro.
        OptionalDependencyError: A ``.xacro`` file without the ``xacro`` extra.
    """
    limits = URDFLimits() if limits is None else limits
    if not isinstance(limits, URDFLimits):
        raise URDFError(f"limits must be a URDFLimits, got {type(limits).__name__}")
    package_dirs = _folders(package_dirs or (), "package_dirs")
    allow_paths = _folders(allow_paths, "allow_paths")
    path, data, label = _read(source, from_string, limits, xacro_args, package_dirs)
    root = _parse_xml(data, label)
    _check_elements(root, label)
    _validate.check(root, label, limits)
    from lxml import etree

    text = etree.tostring(root, encoding="unicode")
    urdf = _parse_urdf(text, path, package_dirs, allow_paths, label)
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
        allow_paths=allow_paths,
    )


def _folders(value, what: str) -> tuple[str, ...]:
    """``value`` as a tuple of folder names (a lone string is one folder, not letters)."""
    if isinstance(value, (str, os.PathLike)):
        value = (value,)
    try:
        return tuple(os.fspath(p) for p in value)
    except TypeError as e:
        raise URDFError(f"{what} must be a list of folder paths, got {value!r}") from e


# ---------------------------------------------------------------------- parse
_DECLARATION = re.compile(r"^\s*<\?xml[^>]*\?>")


def _too_large(size: int, label: str, limits: URDFLimits) -> URDFError:
    return URDFError(
        f"the URDF is {size} bytes, more than the limit of {limits.max_bytes}; pass "
        "limits=URDFLimits(max_bytes=...) to read a larger file",
        label,
    )


def _read(
    source,
    from_string: bool,
    limits: URDFLimits,
    xacro_args: Mapping[str, object] | None = None,
    package_dirs: tuple[str, ...] = (),
) -> tuple[Path | None, bytes | str, str]:
    """The file read (``None`` for a string), its bytes (or the string given or the
    expanded xacro, its XML declaration removed: the text is already decoded) and its
    label for messages."""
    if xacro_args is not None and (from_string or not _xacro.is_xacro(source)):
        raise URDFError(
            "xacro_args are given but the source is not a .xacro file; drop xacro_args, "
            "or give the .xacro file",
            "<string>" if from_string else str(source),
        )
    if not from_string and _xacro.is_xacro(source):
        path = Path(source)
        text = _DECLARATION.sub("", _xacro.expand(path, xacro_args, package_dirs), count=1)
        if len(text) > limits.max_bytes:
            raise _too_large(len(text), str(path), limits)
        return path, text, str(path)
    if from_string:
        if isinstance(source, bytes):
            data: bytes | str = source
        else:
            data = _DECLARATION.sub("", str(source), count=1)
        if len(data) > limits.max_bytes:
            raise _too_large(len(data), "<string>", limits)
        return None, data, "<string>"
    try:
        path = Path(source)
    except TypeError as e:
        raise URDFError(f"the URDF must be a path, got {type(source).__name__}") from e
    label = str(path)
    if not path.is_file():
        raise URDFError("no such file; give the path to a .urdf file", label)
    try:
        size = path.stat().st_size
        if size > limits.max_bytes:
            raise _too_large(size, label, limits)
        with path.open("rb") as fh:  # bounded even if the file grows meanwhile
            data = fh.read(limits.max_bytes + 1)
    except OSError as e:
        raise URDFError(f"cannot read the file ({e})", label) from e
    if len(data) > limits.max_bytes:
        raise _too_large(len(data), label, limits)
    return path, data, label


def _parse_xml(data: bytes | str, label: str):
    """The ``<robot>`` element of ``data`` (an lxml element): bytes are decoded as their
    XML declaration (or byte-order mark) says, UTF-8 by default."""
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as e:
        raise URDFError(f"not well-formed XML: {e}", label) from e
    except (ValueError, LookupError) as e:  # an unknown encoding, say
        raise URDFError(f"cannot decode the XML: {e}", label) from e
    if root is None:
        raise URDFError("the file holds no XML element", label)
    if root.tag != "robot":
        raise URDFError(f"the root element is <{root.tag}>, a URDF needs <robot>", label)
    return root


def _parse_urdf(
    text: str,
    path: Path | None,
    package_dirs: tuple[str, ...],
    allow_paths: tuple[str, ...],
    label: str,
):
    """yourdfpy's URDF object of the checked ``text``, validated by yourdfpy (its log
    silenced meanwhile)."""
    import yourdfpy

    handler = _filename_handler(package_dirs, None if path is None else path.parent, allow_paths)
    log = logging.getLogger("yourdfpy")
    previous = log.level
    log.setLevel(logging.CRITICAL)
    try:
        urdf = yourdfpy.URDF.load(
            io.StringIO(text),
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
    """Checks of what this library models: links exist, every joint's type is modelled
    (the tree itself is checked by :func:`._validate.check`)."""
    if not root.findall("link"):
        raise URDFError("the file has no <link>", label)
    for e in root.findall("joint"):
        jname, jtype = e.get("name"), e.get("type")
        if jtype in ("prismatic", "floating", "planar"):
            raise URDFError(
                f"joint {jname!r} is of type {jtype!r}; only revolute, continuous and fixed "
                "joints are modelled (declare it fixed, or remove it)",
                label,
            )
        if jtype not in ("revolute", "continuous", "fixed"):
            raise URDFError(
                f"joint {jname!r} has type {jtype!r}; give one of revolute, continuous, fixed",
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
