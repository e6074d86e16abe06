"""From IMU orientations to the finger's posture and the gravity direction.

IMU layout: IMU 0 is on the finger's base (optional), IMU ``j`` (1..m) on phalanx ``j``
(base to tip). ``mounting[j]`` is the rotation from IMU ``j``'s frame to the frame of
the body it is on (the base link, or the phalanx link); the default is identity: IMU
axes aligned with the link frame.

Orientations ``A_j`` (quaternions ``[w, x, y, z]``, IMU frame to an inertial frame with z
up) come from a filter (:mod:`handmodel.sensing.filters`). For a planar finger every
link turns about the same flexion axis ``a`` (base frame), so with ``R_j(q)`` the
orientation of link ``j`` in the base frame::

    Rot(a, theta_j) = R_{j-1}(0) M_{j-1} A_{j-1}^T A_j M_j^T R_j(0)^T

where ``theta_j`` is the relative angle of phalanx ``j``
(:meth:`~handmodel.model.finger.Finger.relative_angles`) and the base has ``R_0 = I``. The
angle is the *twist* of that rotation about ``a``: the part of the rotation about the
joint axis from the URDF, insensitive to small errors about the other axes.

Accelerometer-only filters do not observe heading (rotation about the vertical), and
each IMU's heading starts arbitrary. :func:`joint_angles` therefore aligns each IMU's
heading at the first sample with the posture the log starts in (default: the URDF
zero, the finger open).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError
from .quaternion import (
    gravity_quat,
    matrix_to_quat,
    quat_conjugate,
    quat_multiply,
    relative_twist,
    rotate,
    twist_angle,
)

STANDARD_GRAVITY = 9.80665
_BLOCK = 32768
_EZ = np.array([0.0, 0.0, 1.0])


def _rot_z(psi: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(psi, float)
    z = np.zeros_like(half)
    return np.stack([np.cos(half), z, z, np.sin(half)], axis=-1)


def _mountings(mounting, count: int) -> np.ndarray:
    if mounting is None:
        return np.broadcast_to(np.eye(3), (count, 3, 3))
    M = np.asarray(mounting, float)
    if M.shape != (count, 3, 3):
        raise InputError(f"mounting must have shape ({count}, 3, 3), got {M.shape}", "mounting")
    return M


def base_orientation(g_base) -> np.ndarray:
    """Zero-heading orientation of the base frame for gravity ``g_base`` (3,) given in
    it [m/s^2]: the quaternion taking base-frame ``-g`` onto the inertial +z."""
    g = np.asarray(g_base, float).reshape(3)
    if not np.all(np.isfinite(g)) or np.linalg.norm(g) == 0:
        raise InputError(f"gravity must be a finite non-zero vector [m/s^2], got {g}", "g")
    return gravity_quat(-g)


@dataclass(frozen=True)
class Posture:
    """The posture recovered from IMUs.

    Attributes:
        theta: (N, m) relative phalanx angles [rad].
        q: (N, n) independent coordinates [rad].
        gravity: (N, 3) gravity in the base frame [m/s^2].
        orientations: (N, K, 4) heading-aligned IMU orientations used.
    """

    theta: np.ndarray
    q: np.ndarray
    gravity: np.ndarray
    orientations: np.ndarray


def joint_angles(
    finger,
    orientations,
    *,
    base: bool = True,
    g_base=(0.0, 0.0, -9.81),
    mounting=None,
    initial_posture=None,
    align_heading: bool = True,
    gravity_magnitude: float | None = None,
) -> Posture:
    """Relative phalanx angles, coordinates and gravity direction from IMU orientations.

    Args:
        finger: The :class:`~handmodel.model.finger.Finger`.
        orientations: (N, K, 4) quaternions, IMU frame to inertial (z up), one IMU per
            phalanx, plus first the base IMU if ``base`` (K = m + 1), else K = m.
        base: Whether ``orientations[:, 0]`` is a base IMU. Without one the base is
            taken as fixed, with gravity ``g_base`` in its frame.
        g_base: Gravity in the base frame [m/s^2] when there is no base IMU.
        mounting: (K_all, 3, 3) IMU-to-link rotations for the base (index 0) and the m
            phalanges; default identity.
        initial_posture: (n,) coordinates [rad] at the first sample, used to align each
            IMU's heading; default zeros (finger open).
        align_heading: Align headings at the first sample (needed for 6-axis filters).
        gravity_magnitude: |g| [m/s^2] for the returned gravity vector; default
            ``|g_base|``.

    Returns:
        A :class:`Posture`.

    Raises:
        InputError: The number of IMUs does not match the finger.
    """
    m = finger.m
    Q = _checked(orientations, m, base)
    N = len(Q)
    M = _mountings(mounting, m + 1)
    Mq = matrix_to_quat(M)  # IMU -> link
    g_mag = float(np.linalg.norm(g_base)) if gravity_magnitude is None else gravity_magnitude
    base_imu = None if base else quat_multiply(base_orientation(g_base), Mq[0])
    heading = None
    if align_heading:
        q0 = np.zeros(finger.n) if initial_posture is None else np.asarray(initial_posture, float)
        first = _unit_block(Q, 0, 1, base_imu)[0]
        heading = _heading(first, Mq, _link_quats(finger, q0))[None]
    # link orientation relative to its zero posture, up to the common world rotation:
    # L_j = A_j M_j^T R_j(0)^T
    zero = _link_quats(finger, np.zeros(finger.n))
    C = quat_multiply(quat_conjugate(Mq), quat_conjugate(zero))[None]
    Mb = quat_conjugate(Mq[0])
    theta = np.empty((N, m))
    gravity = np.empty((N, 3))
    aligned = np.empty((N, m + 1, 4))
    for a in range(0, N, _BLOCK):  # blocks that stay in cache
        b = min(a + _BLOCK, N)
        Qb = _unit_block(Q, a, b, base_imu)
        if heading is not None:
            Qb = quat_multiply(heading, Qb)
        aligned[a:b] = Qb
        L = quat_multiply(Qb, C)
        theta[a:b] = relative_twist(L[:, :-1], L[:, 1:], finger.flexion_axis)
        # gravity in the base frame: R_base^T W^T (0, 0, -g), with W R_base M_0 = A_0
        gravity[a:b] = -g_mag * rotate(quat_multiply(Qb[:, 0], Mb), _EZ, inverse=True)
    q = finger.from_relative_angles(theta)
    return Posture(theta=theta, q=q, gravity=gravity, orientations=aligned)


def _checked(orientations, m: int, base: bool) -> np.ndarray:
    """The (N, K, 4) orientations, K = m + 1 with a base IMU, else m."""
    Q = np.asarray(orientations, float)
    K = m + 1 if base else m
    if Q.ndim != 3 or Q.shape[1:] != (K, 4):
        raise InputError(
            f"orientations must have shape (N, {K}, 4) for a finger with {m} phalanges"
            f"{' and a base IMU' if base else ''}, got {Q.shape}",
            "orientations",
        )
    return Q


def _unit_block(Q: np.ndarray, a: int, b: int, base_imu: np.ndarray | None) -> np.ndarray:
    """Unit quaternions of samples a..b, with the fixed base IMU added if absent."""
    Qb = Q[a:b] / np.linalg.norm(Q[a:b], axis=-1, keepdims=True)
    if base_imu is not None:
        Qb = np.concatenate([np.broadcast_to(base_imu, (b - a, 1, 4)), Qb], axis=1)
    return Qb


def _link_quats(finger, q: np.ndarray) -> np.ndarray:
    """(m + 1, 4) orientations of the base (identity) and phalanx links at ``q``, in the
    base frame."""
    _, R, _ = finger.kinematics(q)
    return matrix_to_quat(np.concatenate([np.eye(3)[None], R[0]], axis=0))


def _heading(first: np.ndarray, Mq: np.ndarray, links: np.ndarray) -> np.ndarray:
    """(m + 1, 4) turns about the inertial z axis that align each IMU's heading at the
    first sample (``first``, (m + 1, 4)) with the link orientations ``links`` of the
    initial posture; the base IMU's turn is zero."""
    # world-from-base at the first sample, from the base IMU
    W = quat_multiply(first[0], quat_conjugate(Mq[0]))
    pred = quat_multiply(W[None], quat_multiply(links, Mq))  # (m+1, 4)
    corr = quat_multiply(pred, quat_conjugate(first))
    psi = twist_angle(corr, _EZ)
    psi[0] = 0.0
    return _rot_z(psi)
