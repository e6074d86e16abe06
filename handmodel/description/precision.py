"""How precisely a URDF writes its joint directions, and the axis tolerance it implies.

Real files write rotations rounded: ``rpy="1.57079 0 0"`` for a quarter turn (LEAP
hand), axes to five digits (D'Claw). Two joint axes meant to be parallel then differ by
a few 1e-6 rad, which a fixed tolerance either rejects (the flexion joint is held) or
accepts only for the planarity check while the compiled planar backend refuses it.

This module bounds the misalignment the file's own rounding explains:

* a number is taken as rounded to its last written digit: it may be off by half a unit
  in that place (``1.57079`` by 5e-6, ``1e-8`` by 5e-9); a number whose value is an
  integer (``0``, ``1``, ``-1.0``) is taken as exact;
* between two joints of a chain, the rotations that can tilt one axis against the other
  are the ``<origin rpy>`` of every joint (fixed or movable) on the path after the
  first joint, plus the two ``<axis xyz>``: to first order the misalignment is at most
  the sum of their roundings [rad].

:func:`axis_rounding` is that sum over a chain; :func:`axis_tolerance` clips it to
``[floor, AXIS_TOL_CEILING]``. A file whose rounding exceeds the ceiling (1e-4 rad,
0.006 deg) is too coarse to say its axes are parallel: its axes are then judged at the
ceiling.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

from . import urdf as _urdf

#: The largest axis tolerance any file earns from its rounding [rad].
AXIS_TOL_CEILING = 1e-4


def written_rounding(text: str) -> float:
    """Half a unit in the last written digit of one number [same unit as the number].

    ``"1.57079"`` -> 5e-6, ``"-8.8281E-17"`` -> 5e-21, ``"0"``, ``"1.0"`` -> 0 (integers
    are exact); text that is not a number -> 0.
    """
    s = text.strip().lower()
    try:
        value = float(s)
    except ValueError:
        return 0.0
    if value == int(value) and abs(value) < 1e15:
        return 0.0
    mantissa, _, exponent = s.partition("e")
    decimals = len(mantissa.partition(".")[2])
    exp = int(exponent) if exponent else 0
    return 0.5 * 10.0 ** (exp - decimals)


def _vector_rounding(text: str | None) -> float:
    """Sum of the roundings of the numbers of an attribute like ``"0 1.5708 0"``."""
    return sum(written_rounding(t) for t in (text or "").split())


@lru_cache(maxsize=64)
def _raw_attributes(xml: str) -> dict[str, tuple[float, float]]:
    """``{joint: (rpy rounding, axis rounding)}`` [rad] as written in ``xml``."""
    from lxml import etree

    root = etree.fromstring(xml.encode())
    out = {}
    for e in root.findall("joint"):
        origin, axis = e.find("origin"), e.find("axis")
        rpy = _vector_rounding(None if origin is None else origin.get("rpy"))
        ax = _vector_rounding(None if axis is None else axis.get("xyz"))
        out[e.get("name")] = (rpy, ax)
    return out


def axis_rounding(robot: _urdf.RobotDescription, joints: Sequence[str]) -> float:
    """First-order bound [rad] on how far the file's rounding can tilt the axes of
    ``joints`` (a chain, base to tip) against each other (see the module docstring).

    Joints not on one path are bounded over the path from the first to each other one.
    """
    joints = list(joints)
    if len(joints) < 2 or not robot.xml:
        return 0.0
    raw = _raw_attributes(robot.xml)
    first = joints[0]
    on_path: set[str] = set()
    for j in joints[1:]:
        link = robot.joint(j).child
        while True:
            parent = robot.parent_joint(link)
            if parent is None or parent.name == first:
                break
            on_path.add(parent.name)
            link = parent.parent
    total = sum(raw.get(j, (0.0, 0.0))[0] for j in on_path)
    total += sum(raw.get(j, (0.0, 0.0))[1] for j in joints)
    return float(total)


def axis_tolerance(robot: _urdf.RobotDescription, joints: Sequence[str], floor: float) -> float:
    """The misalignment [rad] (sine of the angle) up to which the axes of ``joints``
    are taken as parallel: :func:`axis_rounding`, clipped to ``[floor,
    AXIS_TOL_CEILING]``."""
    return float(min(max(axis_rounding(robot, joints), floor), AXIS_TOL_CEILING))
