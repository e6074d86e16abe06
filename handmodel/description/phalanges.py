"""Each phalanx's extent in its link frame: :class:`Phalanx`, :func:`measure_phalanges`.

A phalanx spans its joint's axis to the next joint's, or, for the distal phalanx, to the
fingertip: a link fixed to it, a given point, or the farthest extent of its geometry
along the finger. Lengths are in-plane [m], measured at the held configuration (the
finger joints at zero, held joints at their values); nothing else is evaluated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import FingerError, UnknownNameError
from . import urdf as _urdf
from .geometry import geometry_points


@dataclass(frozen=True)
class Phalanx:
    """Geometry of one phalanx, in its link frame.

    Attributes:
        link: Link name.
        joint: The movable joint that moves it (its parent joint).
        start: (3,) proximal end: the link frame origin, on the joint axis [m].
        end: (3,) distal end: the next joint's axis, or the fingertip [m].
        axis: (3,) unit flexion axis in the link frame.
        direction: (3,) unit vector along the phalanx, in the flexion plane.
        normal: (3,) unit palmar normal, ``axis x direction`` as measured; a finger
            turns it to its closing side (:mod:`handmodel.model.closing`).
        length: In-plane distance from ``start`` to ``end`` [m].
    """

    link: str
    joint: str
    start: np.ndarray
    end: np.ndarray
    axis: np.ndarray
    direction: np.ndarray
    normal: np.ndarray
    length: float

    @property
    def midpoint(self) -> np.ndarray:
        """(3,) midpoint of the phalanx in the link frame [m] (hypothesis H1*)."""
        return 0.5 * (self.start + self.end)


def _has_geometry(link) -> bool:
    return bool(link.visuals) or bool(link.collisions)


def measure_phalanges(
    robot: _urdf.RobotDescription,
    joints: Sequence[str],
    phalanges: Sequence[str] | None,
    tip,
    q_full: np.ndarray | None = None,
) -> list[Phalanx]:
    """Phalanx geometry from the chain: each phalanx spans its joint to the next.

    Args:
        robot: The loaded description.
        joints: The finger's movable joints, base to tip.
        phalanges: The phalanx links, base to tip; ``None``: every child link of a
            finger joint that has geometry (else, without any geometry, every one
            carrying more than 1 % of the heaviest one's mass).
        tip: The distal phalanx's far end: a link fixed to it, a (3,) point in its frame
            [m], or ``None`` (a link fixed to it if there is exactly one, or one named
            like a tip, and its origin is off the distal joint's axis; else the
            farthest extent of its geometry along the finger).
        q_full: The model's joint vector [rad] at which joints held between two
            finger joints are placed; default zero.

    Raises:
        UnknownNameError: A phalanx is not the child link of a finger joint.
        FingerError: The phalanges are out of order or none is found, a joint does not
            follow the previous one directly, a phalanx has zero length, or the distal
            phalanx's end cannot be found.
    """
    joints = list(joints)
    parent_joint = {robot.joint(j).child: j for j in joints}
    out: list[Phalanx] = []
    placed = _Placed(robot, q_full)
    for link in _choose_phalanges(robot, joints, phalanges):
        out.append(_measure(placed, joints, link, parent_joint[link], tip, out))
    return out


class _Placed:
    """The model's frames at one configuration (the held one), for measuring."""

    def __init__(self, robot: _urdf.RobotDescription, q_full: np.ndarray | None) -> None:
        import pinocchio as pin

        self.robot = robot
        model = robot.model
        self.data = model.createData()
        q = np.zeros(model.nq) if q_full is None else np.asarray(q_full, float)
        pin.framesForwardKinematics(model, self.data, q)

    def link(self, name: str):
        """World placement of link ``name``'s frame."""
        import pinocchio as pin

        return self.data.oMf[self.robot.model.getFrameId(name, pin.BODY)]

    def joint(self, name: str):
        """World placement of joint ``name``'s frame."""
        return self.data.oMi[self.robot.model.getJointId(name)]


def _choose_phalanges(
    robot: _urdf.RobotDescription, joints: Sequence[str], phalanges: Sequence[str] | None
) -> list[str]:
    """The phalanx links, base to tip (see :func:`measure_phalanges`)."""
    children = [robot.joint(j).child for j in joints]
    if phalanges is None:
        chosen = _default_phalanges(robot, children)
    else:
        chosen = list(phalanges)
        for p in chosen:
            if p not in children:
                raise UnknownNameError(
                    "phalanx", p, children, "a phalanx must be the child link of a finger joint"
                )
        if [children.index(p) for p in chosen] != sorted(children.index(p) for p in chosen):
            raise FingerError("phalanges must be listed base to tip: " + ", ".join(children))
    if not chosen:
        raise FingerError("no phalanx found: give phalanges=[...] explicitly")
    return chosen


def _default_phalanges(robot: _urdf.RobotDescription, children: Sequence[str]) -> list[str]:
    """The child links with geometry, else the ones with a non-negligible mass."""
    with_geometry = [c for c in children if _has_geometry(robot.link(c))]
    if with_geometry:
        return with_geometry
    keep = _massive(robot, children)
    return [c for c, k in zip(children, keep) if k]


def _massive(robot: _urdf.RobotDescription, links: Sequence[str]) -> np.ndarray:
    """(k,) whether each link carries more than 1 % of the heaviest one's mass (all
    true when none has mass)."""
    masses = np.array([_mass(robot.link(name)) for name in links])
    if masses.max() > 0:
        return masses > 0.01 * masses.max()
    return np.ones(len(links), bool)


def _mass(link) -> float:
    return link.inertial.mass if link.inertial else 0.0


def _measure(
    placed: _Placed,
    joints: list[str],
    link: str,
    joint: str,
    tip,
    previous: list[Phalanx],
) -> Phalanx:
    """One phalanx: from its joint's axis to the next joint's, or to the fingertip."""
    import pinocchio as pin

    robot = placed.robot
    model = robot.model
    jid = model.getJointId(joint)
    M_link = model.frames[model.getFrameId(link, pin.BODY)].placement
    axis = M_link.rotation.T @ robot.joint(joint).axis  # joint frame == Pinocchio joint
    start = np.zeros(3)
    nxt = joints.index(joint) + 1
    if nxt < len(joints):
        # next movable joint's origin, in this link frame (held joints between placed)
        njid = model.getJointId(joints[nxt])
        if jid not in _ancestor_ids(model, njid):
            raise FingerError(
                f"joint {joints[nxt]!r} is not below {joint!r} in the tree", joint=joint
            )
        end = placed.link(link).actInv(placed.joint(joints[nxt])).translation
    else:
        end = _tip_point(placed, link, M_link, tip, previous)
    v = end - start
    v_plane = v - (v @ axis) * axis
    length = float(np.linalg.norm(v_plane))
    if length < 1e-9:
        raise FingerError(
            f"phalanx {link!r} has zero length in the flexion plane (its next joint or "
            "tip lies on its own joint axis); fix the joint origin, give tip=..., or "
            "give its contact explicitly",
            link=link,
        )
    u = v_plane / length
    return Phalanx(link, joint, start, end, axis, u, np.cross(axis, u), length)


def _ancestor_ids(model, j: int) -> list[int]:
    out = []
    while j > 0:
        j = model.parents[j]
        out.append(j)
    return out


def _tip_point(placed: _Placed, link, M_link, tip, previous) -> np.ndarray:
    """The distal phalanx's far end in its link frame [m] (see :func:`measure_phalanges`)."""
    robot = placed.robot
    if tip is not None and not isinstance(tip, str):
        end = np.asarray(tip, float).reshape(-1)
        if end.shape != (3,) or not np.all(np.isfinite(end)):
            raise FingerError(f"tip must be a link name or 3 numbers [m], got {tip!r}")
        return end
    if tip is not None:
        return _tip_link_point(robot, link, M_link, tip)
    name = _default_tip_link(robot, link)
    if name is not None:
        end = _tip_link_point(robot, link, M_link, name)
        joint = robot.parent_joint(link)
        if joint is None:
            raise FingerError(
                f"phalanx {link!r} is the root link; a phalanx hangs from its joint", link=link
            )
        axis = M_link.rotation.T @ joint.axis
        if np.linalg.norm(end - (end @ axis) * axis) > _ON_AXIS:
            return end
        # a frame at the joint origin (on its axis) is no fingertip: use the geometry
    return _geometry_tip(placed, link, previous)


#: A tip frame closer than this to the distal joint's axis [m] is taken as on it.
_ON_AXIS = 1e-6


def _default_tip_link(robot, link) -> str | None:
    """The one link fixed to ``link`` (or the one named like a tip among several)."""
    fixed = [j.child for j in robot.child_joints(link) if j.type == "fixed"]
    if len(fixed) > 1:
        named = [f for f in fixed if "tip" in f.lower()]
        fixed = named if len(named) == 1 else fixed
    return fixed[0] if len(fixed) == 1 else None


def _tip_link_point(robot, link, M_link, tip: str) -> np.ndarray:
    """The origin of link ``tip``, rigidly attached to ``link``, in ``link``'s frame."""
    import pinocchio as pin

    model = robot.model
    if tip not in robot.urdf.link_map:
        raise UnknownNameError("link", tip, robot.urdf.link_map, "tip must name a link")
    fid = model.getFrameId(tip, pin.BODY)
    jid = model.getJointId(robot.parent_joint(link).name)
    if model.frames[fid].parentJoint != jid:
        raise FingerError(f"tip link {tip!r} is not rigidly attached to {link!r}", link=link)
    return M_link.actInv(model.frames[fid].placement).translation


def _geometry_tip(placed: _Placed, link, previous) -> np.ndarray:
    """The farthest extent of the geometry fixed to ``link`` (its own, and that of links
    fixed to it) along the finger's extended direction, in ``link``'s frame [m]."""
    pts = _rigid_geometry_points(placed, link)
    if len(pts) == 0:
        raise FingerError(
            f"cannot find the length of the distal phalanx {link!r}: it has no tip link and "
            "no usable geometry; add a link fixed to it at the fingertip, or pass tip=...",
            link=link,
        )
    if previous:
        u = _extended_direction(placed, link, previous[-1])
    else:
        centre = pts.mean(axis=0)
        u = centre / max(np.linalg.norm(centre), 1e-12)
    along = pts @ u
    return u * float(along.max())


def _extended_direction(placed: _Placed, link, prev: Phalanx) -> np.ndarray:
    """The previous phalanx's direction in ``link``'s frame, the finger joints at zero
    (held joints at their values)."""
    Ra = placed.link(prev.link).rotation
    Rb = placed.link(link).rotation
    return Rb.T @ Ra @ prev.direction


def _rigid_geometry_points(placed: _Placed, link: str) -> np.ndarray:
    """Points on ``link``'s geometry and on that of every link fixed to it (through
    fixed joints), in ``link``'s frame [m]."""
    robot = placed.robot
    M = placed.link(link)
    out, stack = [], [link]
    while stack:
        name = stack.pop()
        pts = geometry_points(robot, name)
        if len(pts):
            rel = M.actInv(placed.link(name)) if name != link else None
            out.append(pts if rel is None else pts @ rel.rotation.T + rel.translation)
        stack.extend(j.child for j in robot.child_joints(name) if j.type == "fixed")
    return np.vstack(out) if out else np.zeros((0, 3))
