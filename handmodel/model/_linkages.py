"""Private: the passive bars of a closed-chain linkage, told apart from fingers.

A URDF is a tree, so a four-bar linkage is written as open chains: the Robotiq 2F-85 and
2F-140 drive each finger (outer knuckle, then the inner finger and its pad) through
``finger_joint``, and write the linkage's second bar (the inner knuckle) as a chain of
its own from the palm, its joint a ``<mimic>`` of ``finger_joint``, its far end left
loose where the tree cuts the loop. Such a chain is a *linkage bar*, not a finger, when
all of these hold (:func:`split_linkages`):

* it has one movable joint, and its link is a leaf: nothing hangs below it (no distal
  phalanx, no tip or pad frame), so no contact is defined on it;
* that joint is a rigid follower (a ``<mimic>``): no coordinate of its own;
* another chain from the same palm starts with a joint on the same coupling line (the
  same master, multiplier and offset: in a parallel linkage the bar turns as the crank)
  and goes on beyond its first link: the finger the bar belongs to.

A one-link finger that mimics another finger (a parallel gripper's second jaw) is kept:
its line differs in sign from the first jaw's. The bars' joints still follow their
master in the hand's coupling (they are drawn, and weigh on it); they are reported in
:attr:`Hand.linkages <handmodel.model.hand.Hand.linkages>`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ..description import urdf as _urdf


def _line(joint: str, rigid: Mapping) -> tuple[str, float, float]:
    """``(master, multiplier, offset)`` of ``joint`` through chained mimics (its own
    line ``(joint, 1, 0)`` if it follows nothing)."""
    mult, off, seen = 1.0, 0.0, {joint}
    while joint in rigid:
        m = rigid[joint]
        mult, off = mult * m.multiplier, mult * m.offset + off
        joint = m.master
        if joint in seen:  # a cycle is refused elsewhere
            break
        seen.add(joint)
    return joint, mult, off


def _is_leaf(robot: _urdf.RobotDescription, link: str) -> bool:
    return not robot.child_joints(link)


def _same(a: tuple[str, float, float], b: tuple[str, float, float]) -> bool:
    return a[0] == b[0] and abs(a[1] - b[1]) <= 1e-9 and abs(a[2] - b[2]) <= 1e-9


def split_linkages(
    robot: _urdf.RobotDescription, found: Sequence[tuple[str, list[str]]], rigid: Mapping
) -> tuple[list[tuple[str, list[str]]], dict[str, str]]:
    """The chains that are fingers, and ``{bar link: joint}`` of the linkage bars (see
    the module docstring).

    Args:
        robot: The loaded description.
        found: ``[(palm, chain)]``, each chain's movable joints base to tip.
        rigid: The rigid couplings ``{follower: Mimic}``.
    """
    lines = {id(chain): _line(chain[0], rigid) for _, chain in found}

    def continues(chain: list[str]) -> bool:
        return len(chain) > 1 or not _is_leaf(robot, robot.joint(chain[0]).child)

    bars: dict[str, str] = {}
    kept = []
    for palm, chain in found:
        j = chain[0]
        link = robot.joint(j).child
        bar = (
            len(chain) == 1
            and j in rigid
            and _is_leaf(robot, link)
            and any(
                p == palm
                and other is not chain
                and continues(other)
                and _same(lines[id(other)], lines[id(chain)])
                for p, other in found
            )
        )
        if bar:
            bars[link] = j
        else:
            kept.append((palm, chain))
    return kept, bars
