"""Private: the coefficients of a planar chain, derived once from its Pinocchio model.

The derivation is in :mod:`handmodel.model.backends.planar`; this module computes, for
the reference posture ``q = 0``, each body's rotation angle row ``Phi_j``, its level
(index of its distinct angle row), and the coefficients over the features
``F = [1, cos(phi_1..L), sin(phi_1..L)]`` of the phalanx frames and of gravity.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ._frames import skew

#: How far from parallel to the flexion axis a moving joint axis may be (sine of the
#: angle) for the chain to be compiled, at least; a file whose written precision
#: explains more (:func:`~handmodel.description.precision.axis_rounding`) earns that
#: much, up to :data:`~handmodel.description.precision.AXIS_TOL_CEILING`. Looser axes
#: fall back to Pinocchio.
AXIS_TOL = 1e-12


class NotCompilable(Exception):
    """The model is not a planar chain this module can evaluate (internal)."""


@dataclass(frozen=True)
class ChainTerms:
    """Everything a :class:`~handmodel.model.backends.planar.PlanarChain` is built from.

    Attributes:
        levels: (L, n) distinct non-zero body angle rows ``Phi`` [rad/rad].
        parents: Per level, the level of the body it turns from (0: the base).
        axis: (3,) unit flexion axis ``z`` in the base frame.
        plane: (3, 2) orthonormal basis of the plane normal to ``z``.
        links: Per phalanx link frame, its coefficients (see :func:`_link_terms`).
        gravity: (K, 3, n) gravity coefficients, or ``None`` when not compiled.
        gravity_reason: Why gravity is not compiled (else empty).
    """

    levels: np.ndarray
    parents: tuple[int, ...]
    axis: np.ndarray
    plane: np.ndarray
    links: tuple[dict, ...]
    gravity: np.ndarray | None
    gravity_reason: str = ""


def plane_basis(z: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis ``e1, e2`` of the plane normal to ``z``, ``e1 x e2 = z``."""
    k = int(np.argmin(np.abs(z)))
    a = np.zeros(3)
    a[k] = 1.0
    e1 = a - (a @ z) * z
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    return np.column_stack([e1, e2])


def rotation_term(
    level: int, v: np.ndarray, phi: np.ndarray, L: int, z: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of ``Rot(z, phi_level) v`` and of its Jacobian, (K, 3), (K, 3, n).

    Args:
        level: The level of the angle (0: not rotated).
        v: (3,) vector in the base frame at the reference posture.
        phi: (n,) the angle row ``Phi_level`` [rad/rad].
        L: Number of levels (``K = 1 + 2 L`` features).
        z: (3,) unit rotation axis.
    """
    K, n = 1 + 2 * L, len(phi)
    pos = np.zeros((K, 3))
    jac = np.zeros((K, 3, n))
    if level == 0:
        pos[0] = v
        return pos, jac
    vz = (v @ z) * z
    vp = v - vz
    vc = np.cross(z, v)
    pos[0] = vz
    pos[level] = vp
    pos[L + level] = vc
    jac[level] = np.outer(vc, phi)
    jac[L + level] = np.outer(-vp, phi)
    return pos, jac


def _ancestors(model, j: int) -> Iterator[int]:
    while j > 0:
        yield j
        j = model.parents[j]


def _joint_angle(model, data, S, z, j: int, axis_tol: float) -> tuple[np.ndarray | None, str]:
    """Joint ``j``'s contribution ``s_j S_j`` to its body's angle row, or ``None`` and
    why it cannot be compiled (a zero row for a joint no coordinate moves)."""
    import pinocchio as pin

    joint = model.joints[j]
    name = model.names[j]
    if joint.nq != 1 or joint.nv != 1:
        return None, f"joint {name!r} is not a one-coordinate joint"
    row = S[joint.idx_q]
    if not np.any(row != 0):
        return np.zeros_like(row), ""
    sub = np.asarray(pin.getJointJacobian(model, data, j, pin.LOCAL)).reshape(6, -1)
    sub = sub[:, joint.idx_v]
    lin, ang = sub[:3], sub[3:]
    if np.linalg.norm(lin) > AXIS_TOL or abs(np.linalg.norm(ang) - 1.0) > 1e-9:
        return None, f"joint {name!r} is not a revolute joint about its origin"
    w = data.oMi[j].rotation @ ang
    if np.linalg.norm(np.cross(w, z)) > axis_tol:
        return None, (
            f"joint {name!r} moves with the coordinates and its axis "
            f"{np.round(w, 9).tolist()} is not parallel to the flexion axis"
        )
    return np.sign(w @ z) * row, ""


def _body_angles(model, data, S, z, axis_tol) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Per body: its angle row ``Phi_j`` (nj, n), whether its placement compiles, and
    why not."""
    nj, n = model.njoints, S.shape[1]
    ok = np.ones(nj, bool)
    why = [""] * nj
    phi = np.zeros((nj, n))
    for j in range(1, nj):
        p = model.parents[j]
        ok[j], why[j] = ok[p], why[p]
        step, reason = _joint_angle(model, data, S, z, j, axis_tol)
        if step is None:
            ok[j], why[j] = False, reason
        elif not np.any(step != 0):
            phi[j] = phi[p]
        else:
            phi[j] = phi[p] + step
    return phi, ok, why


def _levels(model, phi: np.ndarray) -> tuple[np.ndarray, list[int], np.ndarray]:
    """The distinct non-zero angle rows (L, n), the parent level where each first
    appears, and each body's level (0: not rotated)."""
    nj, n = phi.shape
    rows: list[tuple] = []
    parents: list[int] = []
    level = np.zeros(nj, int)
    for j in range(1, nj):
        key = tuple(phi[j])
        if not any(key):
            continue
        if key not in rows:
            rows.append(key)
            parents.append(int(level[model.parents[j]]))
        level[j] = rows.index(key) + 1
    return np.array(rows, float).reshape(len(rows), n), parents, level


def _joint_origins(model, data, phi, level, L, z) -> tuple[np.ndarray, np.ndarray]:
    """World position coefficients (nj, K, 3) of every joint origin and of their
    Jacobians (nj, K, 3, n), parents first."""
    nj, n = phi.shape
    K = 1 + 2 * L
    pos = np.zeros((nj, K, 3))
    jac = np.zeros((nj, K, 3, n))
    for j in range(1, nj):
        p = model.parents[j]
        d = data.oMi[j].translation - data.oMi[p].translation
        tp, tj = rotation_term(level[p], d, phi[p], L, z)
        pos[j] = pos[p] + tp
        jac[j] = jac[p] + tj
    return pos, jac


def _rotation_coefficients(R0: np.ndarray, level: int, L: int, z: np.ndarray) -> np.ndarray:
    """(K, 3, 3) coefficients of ``Rot(z, phi_level) R0``."""
    out = np.zeros((1 + 2 * L, 3, 3))
    if level == 0:
        out[0] = R0
        return out
    zz = np.outer(z, z) @ R0
    out[0] = zz
    out[level] = R0 - zz
    out[L + level] = skew(z) @ R0
    return out


def _link_terms(data, jid, t_link, R_link, phi, level, pos, jac, L, z) -> dict:
    """Coefficients of one phalanx link frame, placed at ``t_link``, ``R_link`` in the
    frame of joint ``jid``."""
    R0 = data.oMi[jid].rotation
    t_link = np.array(t_link, float)
    R_link = np.array(R_link, float)
    tp, tj = rotation_term(level[jid], R0 @ t_link, phi[jid], L, z)
    return {
        "level": int(level[jid]),
        "phi": phi[jid].copy(),
        "R0": R0.copy(),
        "t_link": t_link,
        "R_link": R_link,
        "base_pos": pos[jid].copy(),
        "base_jac": jac[jid].copy(),
        "pos": pos[jid] + tp,
        "jac": jac[jid] + tj,
        "rot": _rotation_coefficients(data.oMi[jid].rotation @ R_link, level[jid], L, z),
    }


def _gravity_terms(model, data, S, phi, level, ok, why, jac, L, z):
    """(K, 3, n) gravity coefficients summed over every body whose weight does work on
    the coordinates, or ``None`` and why not."""
    K, n = 1 + 2 * L, S.shape[1]
    G = np.zeros((K, 3, n))
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if inertia.mass == 0:
            continue
        moves = any(np.any(S[model.joints[i].idx_q] != 0) for i in _ancestors(model, j))
        if not moves:
            continue
        if not ok[j]:
            return None, f"body of joint {model.names[j]!r}: {why[j]}"
        R0 = data.oMi[j].rotation
        _, tj = rotation_term(level[j], R0 @ inertia.lever, phi[j], L, z)
        G -= inertia.mass * (jac[j] + tj)
    return G, ""


def chain_terms(
    model,
    S: np.ndarray,
    c: np.ndarray,
    axis: np.ndarray,
    joint_ids,
    link_translations,
    link_rotations,
    axis_tol: float = AXIS_TOL,
) -> ChainTerms:
    """Compile the planar kinematics of a Pinocchio model under a coupling.

    Args:
        model: Pinocchio model (every joint one revolute coordinate).
        S: (nq, n) coupling matrix, rows in the model's configuration order.
        c: (nq,) coupling offsets [rad].
        axis: (3,) flexion axis in the base frame.
        joint_ids: Parent joint id of each phalanx link frame.
        link_translations: (m, 3) each phalanx link frame's origin in its joint frame [m].
        link_rotations: (m, 3, 3) each phalanx link frame's orientation in its joint frame.
        axis_tol: Sine of the largest angle between a moving joint's axis and ``axis``
            compiled as parallel (the joint then turns about ``axis``).

    Raises:
        NotCompilable: The phalanx frames cannot be compiled (the message says why).
    """
    import pinocchio as pin

    S = np.asarray(S, float)
    c = np.asarray(c, float)
    z = np.asarray(axis, float)
    z = z / np.linalg.norm(z)
    data = model.createData()
    pin.computeJointJacobians(model, data, c)

    phi, ok, why = _body_angles(model, data, S, z, axis_tol)
    levels, parents, level = _levels(model, phi)
    L = len(levels)
    pos, jac = _joint_origins(model, data, phi, level, L, z)
    links = []
    for jid, t_link, R_link in zip(joint_ids, link_translations, link_rotations):
        jid = int(jid)
        if not ok[jid]:
            raise NotCompilable(why[jid])
        links.append(_link_terms(data, jid, t_link, R_link, phi, level, pos, jac, L, z))
    G, reason = _gravity_terms(model, data, S, phi, level, ok, why, jac, L, z)
    return ChainTerms(levels, tuple(parents), z, plane_basis(z), tuple(links), G, reason)
