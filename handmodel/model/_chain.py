"""Private: a finger chain's joint angles as affine maps of its coordinates.

Computed once when a :class:`~handmodel.Finger` is built, from its description,
coupling and phalanges: the URDF limits of the chain joints, the coordinate limits they
imply, the relative phalanx angles, and the joints above the phalanges that no
coordinate moves (:func:`held_above`).

Contradictory limits: a follower joint (a joint one coordinate moves through a
multiplier ``a`` and offset ``b``) whose URDF range, mapped to the coordinate, leaves
nothing (or a single point) of the range the coordinate's own master joint allows, as
on the Robotiq 2F-85 (``left_inner_finger_joint`` mimics ``finger_joint`` with
multiplier -1 but has limits [0, 0.8757]: the allowed range collapses to [0, 0]), is
taken as a sign error of the file. Rule: the follower's limits are ignored (for
:attr:`~handmodel.Finger.lower`/``upper`` and ``within_limits``), the master's range
stands, and a :class:`~handmodel.exceptions.LimitsWarning` names both joints.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..description import urdf as _urdf
from ..description.tree import Phalanx
from ..exceptions import LimitsWarning
from .coupling import Coupling

#: A range narrower than this [rad] after intersecting with the master's is collapsed.
_COLLAPSED = 1e-9


@dataclass(frozen=True)
class ChainMaps:
    """Affine maps of the coordinates ``q`` (n,) [rad] over a finger's chain joints.

    Attributes:
        St: (n, k) transpose of the chain joints' rows of ``S``: chain angles are
            ``q @ St + c``.
        c: (k,) chain joint offsets [rad].
        joint_lower: (k,) URDF lower limit of each chain joint [rad].
        joint_upper: (k,) URDF upper limit of each chain joint [rad].
        lower: (n,) coordinate lower limits [rad] (``-inf`` where none).
        upper: (n,) coordinate upper limits [rad] (``inf`` where none).
        relative: (m, n) relative phalanx angles ``theta = relative @ q + relative_offset``.
        relative_offset: (m,) [rad].
    """

    St: np.ndarray
    c: np.ndarray
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    relative: np.ndarray
    relative_offset: np.ndarray


def chain_maps(
    robot: _urdf.RobotDescription,
    coupling: Coupling,
    joints: Sequence[str],
    phalanges: Sequence[Phalanx],
    axis_sign: np.ndarray,
    name: str = "finger",
) -> ChainMaps:
    """The maps of a chain (see :class:`ChainMaps`).

    Args:
        robot: The loaded description.
        coupling: ``q_full = S q + c`` over every model joint.
        joints: The chain's movable joints, base to tip.
        phalanges: Its phalanges, base to tip.
        axis_sign: (k,) sign of each joint's axis along the flexion axis.
        name: The finger's name, for the warning.

    Warns:
        LimitsWarning: A follower's limits contradict its master's (see the module
            docstring); they are ignored.
    """
    model = robot.model
    vidx = np.array([model.joints[model.getJointId(j)].idx_v for j in joints])
    infos = [
        _consistent_limits(robot, coupling, info, v, name)
        for info, v in zip([robot.joint(j) for j in joints], vidx)
    ]
    lower, upper = _coordinate_limits(coupling, infos, vidx)
    relative, offset = _relative_matrix(coupling, joints, phalanges, vidx, axis_sign)
    return ChainMaps(
        np.ascontiguousarray(coupling.S[vidx].T),
        coupling.c[vidx],
        np.array([i.lower for i in infos]),
        np.array([i.upper for i in infos]),
        lower,
        upper,
        relative,
        offset,
    )


def _consistent_limits(robot, coupling: Coupling, info, v: int, name: str):
    """``info``, or a copy with infinite limits when they contradict the master's."""
    row = coupling.S[v]
    nz = np.flatnonzero(np.abs(row) > 1e-15)
    if len(nz) != 1 or not (np.isfinite(info.lower) or np.isfinite(info.upper)):
        return info
    k = int(nz[0])
    master = coupling.coordinate_names[k]
    if master == info.name or master not in robot.joints:
        return info
    m = robot.joint(master)
    a, b = row[k], coupling.c[v]
    lo, hi = sorted(((info.lower - b) / a, (info.upper - b) / a))
    width_master = m.upper - m.lower
    common = min(hi, m.upper) - max(lo, m.lower)
    if not (np.isfinite(width_master) and width_master > _COLLAPSED) or common > _COLLAPSED:
        return info
    warnings.warn(
        LimitsWarning(
            f"finger {name!r}: joint {info.name!r} follows {master!r} as {a:g} * "
            f"{master} + {b:g}, so its limits [{info.lower:g}, {info.upper:g}] allow "
            f"{master} only [{lo:g}, {hi:g}], which leaves nothing of {master}'s own range "
            f"[{m.lower:g}, {m.upper:g}]; the file contradicts itself (a sign?): "
            f"{info.name}'s limits are ignored, {master}'s range stands",
            joint=info.name,
            master=master,
        ),
        stacklevel=4,
    )
    return dataclasses.replace(info, lower=-np.inf, upper=np.inf)


def _coordinate_limits(coupling: Coupling, infos, vidx) -> tuple[np.ndarray, np.ndarray]:
    """(n,) lower and upper coordinate limits [rad] from the URDF limits of the joints
    that one coordinate alone moves."""
    n, S = coupling.n, coupling.S
    lower = np.full(n, -np.inf)
    upper = np.full(n, np.inf)
    for info, v in zip(infos, vidx):
        row = S[v]
        nz = np.flatnonzero(np.abs(row) > 1e-15)
        if len(nz) != 1:
            continue
        k = nz[0]
        a, b = row[k], coupling.c[v]
        lo, hi = (info.lower - b) / a, (info.upper - b) / a
        if a < 0:
            lo, hi = hi, lo
        lower[k] = max(lower[k], lo)
        upper[k] = min(upper[k], hi)
    return lower, upper


def _relative_matrix(
    coupling: Coupling, joints, phalanges, vidx, axis_sign
) -> tuple[np.ndarray, np.ndarray]:
    """Relative phalanx angles as an affine function of q: ``theta = A q + b``."""
    rows = np.zeros((len(phalanges), coupling.n_full))
    col = {j: k for k, j in enumerate(joints)}
    index = {j: int(v) for j, v in zip(joints, vidx)}
    prev = 0
    for k, p in enumerate(phalanges):
        stop = col[p.joint] + 1
        for j in joints[prev:stop]:
            rows[k, index[j]] = axis_sign[col[j]]
        prev = stop
    return rows @ coupling.S, rows @ coupling.c


def held_above(robot, coupling: Coupling, phalanges: Sequence[Phalanx]) -> dict[str, float]:
    """``{joint: value}`` [rad] of the movable joints above the phalanges that no
    coordinate moves, base to tip."""
    model = robot.model
    names = coupling.joint_names
    out: list[str] = []
    for p in phalanges:
        j = model.getJointId(p.joint)
        path = []
        while j > 0:
            path.append(model.names[j])
            j = model.parents[j]
        out += [n for n in reversed(path) if n not in out]
    return {
        n: float(coupling.c[names.index(n)])
        for n in out
        if n in names and not np.any(coupling.S[names.index(n)] != 0)
    }
