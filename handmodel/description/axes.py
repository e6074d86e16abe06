"""Joint axes of a URDF's chains at a posture, and which of them are parallel.

A planar finger flexes about parallel axes. This module evaluates the joint axes in the
base frame (the root link's; :func:`joint_axes`), checks a chain's moving joints are
parallel within the tolerance its file's precision earns (:func:`chain_tolerance`,
:func:`check_planar`), and tells the flexion joints of a chain from the held ones
(:func:`flexion_suffix`, :func:`flexion_joints`). Axes are unit vectors, tolerances
sines of angles.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from ..exceptions import PlanarityError
from . import urdf as _urdf
from .precision import axis_tolerance

#: Sine of the largest angle between two joint axes still taken as parallel.
PARALLEL_TOL = 1e-6


def joint_axes(
    robot: _urdf.RobotDescription, joints: Sequence[str], q_full: np.ndarray | None = None
) -> np.ndarray:
    """(k, 3) unit axis of each joint in the base frame (the root link's frame).

    Args:
        robot: The loaded description.
        joints: Movable joint names.
        q_full: The model's joint vector [rad] to evaluate the axes at; default: every
            joint at zero.
    """
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq) if q_full is None else q_full)
    axes = [data.oMi[model.getJointId(j)].rotation @ robot.joint(j).axis for j in joints]
    return np.array(axes, float).reshape(len(axes), 3)


def chain_tolerance(robot: _urdf.RobotDescription, joints: Sequence[str]) -> float:
    """The parallel-axis tolerance of a chain (sine of the angle): the misalignment the
    file's rounding explains (:func:`~handmodel.description.precision.axis_rounding`),
    at least :data:`PARALLEL_TOL`, at most
    :data:`~handmodel.description.precision.AXIS_TOL_CEILING`."""
    return axis_tolerance(robot, joints, PARALLEL_TOL)


def check_planar(
    robot: _urdf.RobotDescription,
    joints: Sequence[str],
    q_full: np.ndarray | None = None,
    tol: float | None = None,
) -> np.ndarray:
    """The base-frame axes of a chain's joints (see :func:`joint_axes`), checked parallel.

    Args:
        robot: The loaded description.
        joints: The chain's moving joints, base to tip.
        q_full: The model's joint vector [rad] (held joints at their values).
        tol: Sine of the largest angle taken as parallel; default
            :func:`chain_tolerance`.

    Raises:
        PlanarityError: A joint's axis is not parallel to the first one's.
    """
    axes = joint_axes(robot, joints, q_full)
    tol = chain_tolerance(robot, joints) if tol is None else tol
    for j, axis in zip(joints[1:], axes[1:]):
        if np.linalg.norm(np.cross(axes[0], axis)) > tol:
            raise PlanarityError(
                f"joint {j!r} flexes about {np.round(axis, 6).tolist()} in the base frame, "
                f"not parallel to {joints[0]!r} ({np.round(axes[0], 6).tolist()}); a planar "
                f"finger needs parallel flexion axes: hold the out-of-plane joint "
                f"(locked={{{j!r}: 0.0}}) or fix its <axis>",
                joint=j,
            )
    return axes


def flexion_suffix(robot, chain: Sequence[str]) -> list[str]:
    """The distal joints of a chain whose axes are parallel to the last one's (all
    joints at zero)."""
    axes = joint_axes(robot, chain)
    ref = axes[-1]
    tol = chain_tolerance(robot, chain)
    k = len(chain) - 1
    while k > 0 and np.linalg.norm(np.cross(ref, axes[k - 1])) <= tol:
        k -= 1
    return list(chain[k:])


def flexion_joints(
    robot: _urdf.RobotDescription,
    chain: Sequence[str],
    q_full: np.ndarray | None = None,
    fixed: Collection[str] = (),
) -> tuple[list[str], dict[str, str]]:
    """Which joints of a chain flex the finger at its held configuration, and why the
    others are held.

    The flexion axis is the distal joint's. Evaluated with every joint at ``q_full``
    (the held joints at their held values), a joint whose axis is parallel to it (within
    :func:`chain_tolerance`) is a flexion joint, wherever it sits in the chain: a held
    abduction joint between the knuckle flexion joint and the rest of the finger (LEAP
    hand) leaves the knuckle joint parallel to the others. A joint in ``fixed`` (already
    held: a synergy joint, a follower of a held joint, a joint the caller holds) is
    never a flexion joint. The others are held, each with its reason.

    Args:
        robot: The loaded description.
        chain: The chain's movable joints, base to tip.
        q_full: The model's joint vector [rad] at the held configuration; default zero.
        fixed: Joints held whatever their axis.

    Returns:
        The flexion joints (base to tip) and ``{held joint: reason}``.
    """
    chain = list(chain)
    fixed = set(fixed)
    axes = joint_axes(robot, chain, q_full)
    ref = axes[-1]
    tol = chain_tolerance(robot, chain)
    flex: list[str] = []
    held: dict[str, str] = {}
    for j, axis in zip(chain, axes):
        if j in fixed:
            continue
        off = float(np.linalg.norm(np.cross(ref, axis)))
        if off <= tol:
            flex.append(j)
        else:
            held[j] = (
                f"its axis is {np.degrees(np.arcsin(min(off, 1.0))):.3g} deg off the "
                f"flexion axis of {chain[-1]!r} at the held configuration (tolerance "
                f"{tol:.2g}): abduction/rotation, not flexion"
            )
    return flex, held
