"""Unit quaternions ``[w, x, y, z]``, batched over any leading shape.

A quaternion here maps vectors of a body (IMU) frame to a reference frame, as the
rotation matrix :func:`quat_to_matrix` returns. Conversions (matrices, rotation vectors:
the logarithm) and rotating vectors are scipy's
:class:`~scipy.spatial.transform.Rotation` (vectorised); this module fixes the
``[w, x, y, z]`` convention and the broadcasting over leading axes (``(..., 4)``
arrays). Written out in numpy: the product (:func:`quat_multiply`, an order of
magnitude faster than scipy's composition on large batches), the exponential
(:func:`quat_exp`, taken once per filter step on a few IMUs, where scipy's per-call
overhead dominates), and what scipy has no batched form of: the smallest rotation onto
the vertical (:func:`gravity_quat`) and the swing-twist angle (:func:`twist_angle`,
:func:`relative_twist`).

scipy is imported on first use, so that importing :mod:`handmodel.sensing` stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from scipy.spatial.transform import Rotation


def _rotation_class() -> type[Rotation]:
    from scipy.spatial.transform import Rotation

    return Rotation


def _flat(a: np.ndarray, *tail: int) -> np.ndarray:
    """``a`` as a writable C-contiguous float array of shape (-1, *tail) (scipy's
    compiled path rejects read-only views such as broadcasts)."""
    return np.require(np.reshape(a, (-1, *tail)), float, ["C", "W"])


def as_rotation(q: np.ndarray) -> Rotation:
    """(..., 4) quaternions ``[w, x, y, z]`` -> a flat :class:`Rotation` of ``prod(...)``.

    scipy's fast (compiled) path takes one leading axis, so the leading shape is
    flattened; :func:`as_quat` restores it.
    """
    return _rotation_class().from_quat(_flat(q, 4), scalar_first=True)


def as_quat(r: Rotation, shape: tuple[int, ...] = ()) -> np.ndarray:
    """A :class:`Rotation` -> (*shape, 4) quaternions ``[w, x, y, z]``."""
    return r.as_quat(scalar_first=True).reshape(*shape, 4)


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p q`` of (..., 4) quaternions (broadcast): the rotation ``q``
    first, then ``p``.

    Written out in numpy rather than composed as :class:`Rotation` objects: on the
    batches the sensing chain multiplies (10^5 quaternions a block) scipy's composition
    is an order of magnitude slower. Unlike a :class:`Rotation` the factors need not be
    unit quaternions (the first-order filter step multiplies by ``(0, omega)``).
    """
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(np.broadcast_shapes(p.shape, q.shape))
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), (..., 4)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=float)
    return as_rotation(q).as_matrix().reshape(*q.shape[:-1], 3, 3)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions with ``w >= 0``.

    The matrices are taken as rotations (not re-orthogonalised).
    """
    R = np.asarray(R, dtype=float)
    q = as_quat(_rotation_class().from_matrix(_flat(R, 3, 3), assume_valid=True), R.shape[:-2])
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``v`` (..., 3) [rad]:
    ``(cos(|v|/2), sin(|v|/2) v / |v|)``.

    Written out rather than through ``Rotation.from_rotvec``: the Mahony filter takes
    one exponential per sample on a handful of IMUs, where scipy's per-call overhead
    doubles the cost of the step.
    """
    v = np.asarray(v, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), k * v], axis=-1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] of unit quaternions (..., 4), angle in [0, pi]."""
    q = np.asarray(q, dtype=float)
    return as_rotation(q).as_rotvec().reshape(*q.shape[:-1], 3)


def rotate(q: np.ndarray, v: np.ndarray, *, inverse: bool = False) -> np.ndarray:
    """Rotate (..., 3) vectors ``v`` by (..., 4) unit quaternions ``q`` (broadcast):
    ``R(q) v``, or ``R(q)^T v`` with ``inverse``."""
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    r = as_rotation(np.broadcast_to(q, (*shape, 4)))
    return r.apply(_flat(np.broadcast_to(v, (*shape, 3)), 3), inverse=inverse).reshape(*shape, 3)


def gravity_quat(acc: np.ndarray) -> np.ndarray:
    """Orientation with zero heading that maps the measured up direction to +z.

    The rotation of smallest angle taking the IMU-frame unit vector ``a / |a|`` onto the
    inertial ``e_z``: (..., 3) accelerometer readings -> (..., 4) quaternions. (The
    half-way quaternion ``[1 + a . e_z, a x e_z]``, normalised; upside down, the turn
    is about x.)
    """
    a = np.asarray(acc, float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    ez = np.broadcast_to([0.0, 0.0, 1.0], a.shape)
    w = 1.0 + np.sum(a * ez, axis=-1, keepdims=True)
    v = np.cross(a, ez)
    q = np.concatenate([w, v], axis=-1)
    flip = w[..., 0] < 1e-9  # upside down: any horizontal axis, use x
    q[flip] = [0.0, 1.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def twist_angle(quat: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation about the unit ``axis`` in the swing-twist
    decomposition of ``quat`` (..., 4); in (-pi, pi]."""
    quat = np.asarray(quat, dtype=float)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    s = np.einsum("...i,i->...", quat[..., 1:], axis)
    ang = 2 * np.arctan2(s, quat[..., 0])
    return (ang + np.pi) % (2 * np.pi) - np.pi


def relative_twist(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``twist_angle(conj(a) b, axis)`` [rad] for (..., 4) quaternions, from the two
    parts of the product the twist needs (its scalar part and its projection on
    ``axis``), without forming the rest."""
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
