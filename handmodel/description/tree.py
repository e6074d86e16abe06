"""The kinematic tree of a URDF: finger chains and palms.

The one place that walks a description's tree: which movable joints form the serial
chain of a finger (:func:`serial_chain`) and which chains leave a palm
(:func:`find_fingers`). Which joints of a chain flex about parallel axes is
:mod:`handmodel.description.axes`'s (:func:`flexion_suffix`, :func:`flexion_joints`,
:func:`check_planar`), how to name the fingers :mod:`handmodel.description.names`'s
(:func:`finger_names`), each phalanx's extent in its link frame
:mod:`handmodel.description.phalanges`'s (:func:`measure_phalanges`, :class:`Phalanx`);
their names stay importable from here. Nothing here evaluates a posture.
"""

from __future__ import annotations

from collections.abc import Collection

from ..exceptions import FingerError
from . import urdf as _urdf
from .axes import (  # noqa: F401  (kept importable here)
    PARALLEL_TOL,
    chain_tolerance,
    check_planar,
    flexion_joints,
    flexion_suffix,
    joint_axes,
)
from .names import FINGER_WORDS, finger_names  # noqa: F401  (kept importable here)
from .phalanges import Phalanx, measure_phalanges  # noqa: F401  (kept importable here)


# ---------------------------------------------------------------------- finger search
def _branches(robot, link, skip):
    out = []
    for j in robot.child_joints(link):
        if j.name in skip:
            continue
        if (j.type in _urdf.MOVABLE_TYPES) or _movable_below(robot, j.child, skip):
            out.append(j)
    return out


def _movable_below(robot, link, skip) -> bool:
    """Whether a movable joint not in ``skip`` lies below ``link`` (iterative: a long
    chain of fixed joints must not exhaust Python's recursion)."""
    stack = [link]
    while stack:
        for j in robot.child_joints(stack.pop()):
            if j.name in skip:
                continue
            if j.type in _urdf.MOVABLE_TYPES:
                return True
            stack.append(j.child)
    return False


def _synergy_branch(robot, joint, synergy) -> bool:
    """A branch whose movable joints are all synergy joints."""
    stack, movable = [joint], []
    while stack:
        j = stack.pop()
        if j.type in _urdf.MOVABLE_TYPES:
            movable.append(j.name)
        stack.extend(robot.child_joints(j.child))
    return bool(movable) and all(m in synergy for m in movable)


def find_fingers(
    robot: _urdf.RobotDescription, synergy_joints: Collection[str]
) -> tuple[list[str], list[tuple[str, list[str]]], list[str]]:
    """Palms, ``[(palm, chain)]`` and the movable joints above the palms."""
    synergy = set(synergy_joints)
    skip = {
        j.name
        for j in robot.joints.values()
        if j.name in synergy or _synergy_branch(robot, j, synergy)
    }
    palms: list[str] = []
    found: list[tuple[str, list[str]]] = []
    above: list[str] = []

    def descend(link, pending):
        # walk a serial stretch; returns at a branching link or a leaf
        while True:
            br = _branches(robot, link, skip)
            if len(br) == 0:
                return link, pending, False
            if len(br) > 1:
                return link, pending, True
            j = br[0]
            if j.type in _urdf.MOVABLE_TYPES:
                pending = [*pending, j.name]
            link = j.child

    def explore(palm):
        palms.append(palm)
        for j in _branches(robot, palm, skip):
            first = [j.name] if j.type in _urdf.MOVABLE_TYPES else []
            end, chain, branched = descend(j.child, first)
            if branched:
                above.extend(chain)
                explore(end)
            elif chain:
                found.append((palm, chain))

    start, pre, branched = descend(robot.root_link, [])
    if branched:
        above.extend(pre)
        explore(start)
    elif pre:  # a single finger: its own palm is the root
        found.append((robot.root_link, pre))
        palms.append(robot.root_link)
    palms = [p for p in palms if any(q == p for q, _ in found)]
    return palms, found, above


def serial_chain(robot: _urdf.RobotDescription, start: str | None = None) -> list[str]:
    """The movable joints of the unique serial chain below ``start`` (default: root)."""
    link = start or robot.root_link
    chain: list[str] = []
    while True:
        branches = [
            j
            for j in robot.child_joints(link)
            if j.type in _urdf.MOVABLE_TYPES or _movable_below(robot, j.child, ())
        ]
        if not branches:
            return chain
        if len(branches) > 1:
            raise FingerError(
                f"the model branches at link {link!r} into joints "
                f"{', '.join(j.name for j in branches)}: it is not a single finger; load "
                "it with Hand.from_urdf, or name the finger's joints with chain=[...]",
                link=link,
            )
        j = branches[0]
        if j.type in _urdf.MOVABLE_TYPES:
            chain.append(j.name)
        link = j.child
