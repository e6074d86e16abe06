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
from .mahony import gravity_quat, matrix_to_quat, quat_conjugate, quat_multiply

STANDARD_GRAVITY = 9.80665
_BLOCK = 32768


def twist_angle(quat: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation about the unit ``axis`` in the swing-twist
    decomposition of ``quat`` (..., 4); in (-pi, pi]."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    s = np.einsum("...i,i->...", quat[..., 1:], axis)
    ang = 2 * np.arctan2(s, quat[..., 0])
    return (ang + np.pi) % (2 * np.pi) - np.pi


def _relative_twist(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``twist_angle(conj(a) b, axis)`` without forming the whole product."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    aw, av = a[..., 0], a[..., 1:]
    bw, bv = b[..., 0], b[..., 1:]
    ax, ay, az = axis
    a1, a2, a3 = av[..., 0], av[..., 1], av[..., 2]
    b1, b2, b3 = bv[..., 0], bv[..., 1], bv[..., 2]
    w = aw * bw + a1 * b1 + a2 * b2 + a3 * b3
    cross_axis = ax * (a2 * b3 - a3 * b2) + ay * (a3 * b1 - a1 * b3) + az * (a1 * b2 - a2 * b1)
    s = aw * (bv @ axis) - bw * (av @ axis) - cross_axis
    ang = 2 * np.arctan2(s, w)
    return (ang + np.pi) % (2 * np.pi) - np.pi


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
    Q = np.asarray(orientations, float)
    m = finger.m
    K = m + 1 if base else m
    if Q.ndim != 3 or Q.shape[1:] != (K, 4):
        raise InputError(
            f"orientations must have shape (N, {K}, 4) for a finger with {m} phalanges"
            f"{' and a base IMU' if base else ''}, got {Q.shape}",
            "orientations",
        )
    N = len(Q)
    M = _mountings(mounting, m + 1)
    Mq = matrix_to_quat(M)  # IMU -> link
    g_mag = float(np.linalg.norm(g_base)) if gravity_magnitude is None else gravity_magnitude
    base_imu = quat_multiply(base_orientation(g_base), Mq[0]) if not base else None

    def block(a: int, b: int) -> np.ndarray:
        """Unit quaternions of samples a..b, with the fixed base IMU added if absent."""
        Qb = Q[a:b] / np.linalg.norm(Q[a:b], axis=-1, keepdims=True)
        if base_imu is not None:
            Qb = np.concatenate([np.broadcast_to(base_imu, (b - a, 1, 4)), Qb], axis=1)
        return Qb

    q0 = np.zeros(finger.n) if initial_posture is None else np.asarray(initial_posture, float)
    _, R0, _ = finger.kinematics(np.zeros(finger.n))
    zero = matrix_to_quat(np.concatenate([np.eye(3)[None], R0[0]], axis=0))  # (m+1, 4)
    heading = None
    if align_heading:
        _, Rq, _ = finger.kinematics(q0)
        Rinit = matrix_to_quat(np.concatenate([np.eye(3)[None], Rq[0]], axis=0))
        first = block(0, 1)[0]
        # world-from-base at the first sample, from the base IMU
        W = quat_multiply(first[0], quat_conjugate(Mq[0]))
        pred = quat_multiply(W[None], quat_multiply(Rinit, Mq))  # (m+1, 4)
        corr = quat_multiply(pred, quat_conjugate(first))
        psi = twist_angle(corr, np.array([0.0, 0.0, 1.0]))
        psi[0] = 0.0
        heading = _rot_z(psi)[None]
    # link orientation relative to its zero posture, up to the common world rotation:
    # L_j = A_j M_j^T R_j(0)^T
    C = quat_multiply(quat_conjugate(Mq), quat_conjugate(zero))[None]
    Mb = quat_conjugate(Mq[0])
    theta = np.empty((N, m))
    gravity = np.empty((N, 3))
    aligned = np.empty((N, m + 1, 4))
    for a in range(0, N, _BLOCK):  # blocks that stay in cache
        b = min(a + _BLOCK, N)
        Qb = block(a, b)
        if heading is not None:
            Qb = quat_multiply(heading, Qb)
        aligned[a:b] = Qb
        L = quat_multiply(Qb, C)
        theta[a:b] = _relative_twist(L[:, :-1], L[:, 1:], finger.flexion_axis)
        # gravity in the base frame: R_base^T W^T (0, 0, -g), with W R_base M_0 = A_0;
        # the third row of R_world_from_base is the world's z axis in the base frame
        qb = quat_multiply(Qb[:, 0], Mb)
        w, x, y, z = qb[:, 0], qb[:, 1], qb[:, 2], qb[:, 3]
        gravity[a:b, 0] = -g_mag * 2 * (x * z - w * y)
        gravity[a:b, 1] = -g_mag * 2 * (y * z + w * x)
        gravity[a:b, 2] = -g_mag * (1 - 2 * (x * x + y * y))
    q = finger.from_relative_angles(theta)
    Q = aligned
    return Posture(theta=theta, q=q, gravity=gravity, orientations=Q)
