"""The passive complementary (Mahony) filter of the paper's eq. (27), batched.

Each IMU's orientation ``A`` (rotation from the IMU frame to a fixed inertial frame whose
z axis points up, away from gravity) follows the gyroscope, corrected toward the
direction of gravity the accelerometer sees::

    A_n = A_{n-1} exp((Omega_n + delta_n) dt_n)                           (eq. 27)
    delta_n = k_P (a_n / |a_n|) x (A_{n-1}^T e_z) - b_n
    b_n = b_{n-1} - k_I dt_n (a_n / |a_n|) x (A_{n-1}^T e_z)

with ``Omega`` the measured body rate [rad/s], ``a`` the accelerometer's specific force
[m/s^2] (at rest it reads ``+9.81`` along the IMU's up direction) and ``b`` the estimated
gyroscope bias [rad/s]. The paper writes the first-order step ``A_{n-1}(I + (delta +
Omega) dt)``; ``integration="euler"`` uses that first-order step in quaternion form (as
the ``ahrs`` package does), the default ``"exp"`` the exact exponential map, which agrees
to first order and keeps ``A`` a rotation.

Quaternions are ``[w, x, y, z]`` and map IMU-frame vectors to the inertial frame. The
time loop runs once over the log; every step is vectorised over all IMUs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validation import check_finite
from ..exceptions import InputError, ParameterError


# ---------------------------------------------------------------------- quaternion helpers
def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p q`` of (..., 4) quaternions ``[w, x, y, z]``."""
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
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty((*np.shape(w), 3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions with ``w >= 0``."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    # Shepperd's method: pick the largest of 4 candidate pivots per matrix
    diag = np.stack([tr, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    k = np.argmax(diag, axis=-1)
    out = np.empty((*R.shape[:-2], 4))
    m = k == 0
    s = np.sqrt(np.maximum(1 + tr[m], 1e-300)) * 2
    out[m] = np.stack(
        [
            s / 4,
            (R[m][:, 2, 1] - R[m][:, 1, 2]) / s,
            (R[m][:, 0, 2] - R[m][:, 2, 0]) / s,
            (R[m][:, 1, 0] - R[m][:, 0, 1]) / s,
        ],
        -1,
    )
    for i, (a, b, c) in enumerate(((0, 1, 2), (1, 2, 0), (2, 0, 1)), start=1):
        m = k == i
        Rm = R[m]
        s = np.sqrt(np.maximum(1 + Rm[:, a, a] - Rm[:, b, b] - Rm[:, c, c], 1e-300)) * 2
        vals = np.empty((len(Rm), 4))
        vals[:, 0] = (Rm[:, c, b] - Rm[:, b, c]) / s
        vals[:, 1 + a] = s / 4
        vals[:, 1 + b] = (Rm[:, b, a] + Rm[:, a, b]) / s
        vals[:, 1 + c] = (Rm[:, c, a] + Rm[:, a, c]) / s
        out[m] = vals
    return out * np.where(out[..., :1] < 0, -1.0, 1.0)


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``v`` (..., 3) [rad]."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 0, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), k * v], axis=-1)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] of unit quaternions (..., 4), angle in [0, pi]."""
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    vn = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(vn, q[..., :1])
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(vn > 1e-12, angle / np.where(vn > 0, vn, 1.0), 2.0)
    return k * q[..., 1:]


def gravity_quat(acc: np.ndarray) -> np.ndarray:
    """Orientation with zero heading that maps the measured up direction to +z.

    The rotation of smallest angle taking the IMU-frame unit vector ``a / |a|`` onto the
    inertial ``e_z``: (..., 3) accelerometer readings -> (..., 4) quaternions.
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


# ---------------------------------------------------------------------- the filter
@dataclass(frozen=True)
class MahonyFilter:
    """Passive complementary filter (paper eq. 27), vectorised over IMUs.

    Attributes:
        k_P: Proportional gain of the gravity correction [rad/s].
        k_I: Integral gain of the gyroscope bias estimate [rad/s^2].
        integration: ``"exp"`` (exponential map) or ``"euler"`` (first-order step,
            normalised, as printed in eq. 27 and as the ``ahrs`` package does).
    """

    k_P: float = 1.0
    k_I: float = 0.3
    integration: str = "exp"

    def __post_init__(self) -> None:
        for name in ("k_P", "k_I"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"Mahony gain {name} must be >= 0, got {v}")
        if self.integration not in ("exp", "euler"):
            raise ParameterError(f"integration must be 'exp' or 'euler', got {self.integration!r}")

    def run(
        self,
        gyr,
        acc,
        dt,
        q0=None,
        b0=None,
        progress: Callable[[int], None] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Filter a whole log.

        Args:
            gyr: (N, 3) or (N, K, 3) body rates [rad/s], K IMUs.
            acc: Same shape, specific force [m/s^2].
            dt: Sample period [s]: a scalar, or (N,) with ``dt[n]`` the time from sample
                ``n - 1`` to ``n`` (``dt[0]`` is unused).
            q0: (4,) or (K, 4) initial orientation; default: from the first
                accelerometer sample, zero heading (:func:`gravity_quat`).
            b0: (3,) or (K, 3) initial bias estimate [rad/s]; default zero.
            progress: Called with the number of samples done, every 65536 samples.

        Returns:
            quaternions (N, K, 4) (or (N, 4)) and bias estimates of the same leading shape
            with 3 columns [rad/s].

        Raises:
            InputError: Shapes disagree or a reading is not finite.
        """
        gyr = np.asarray(gyr, dtype=float)
        acc = np.asarray(acc, dtype=float)
        single = gyr.ndim == 2
        if single:
            gyr, acc = gyr[:, None], acc[:, None]
        if gyr.ndim != 3 or gyr.shape[-1] != 3 or acc.shape != gyr.shape:
            raise InputError(
                f"gyr and acc must both have shape (N, 3) or (N, K, 3); got {np.shape(gyr)} "
                f"and {np.shape(acc)}",
                "gyr",
            )
        check_finite(gyr, "gyr")
        check_finite(acc, "acc")
        N, K, _ = gyr.shape
        dts = np.broadcast_to(np.asarray(dt, dtype=float), (N,))
        if not np.all(np.isfinite(dts[1:])) or np.any(dts[1:] <= 0):
            raise InputError("dt must be positive and finite [s]", "dt")
        q = gravity_quat(acc[0]) if q0 is None else np.broadcast_to(q0, (K, 4)).astype(float)
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        b = np.zeros((K, 3)) if b0 is None else np.broadcast_to(b0, (K, 3)).astype(float)
        norms = np.linalg.norm(acc, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            a_unit = np.where(norms > 0, acc / np.where(norms > 0, norms, 1.0), 0.0)
        Q = np.empty((N, K, 4))
        B = np.empty((N, K, 3))
        Q[0], B[0] = q, b
        kP, kI, euler = float(self.k_P), float(self.k_I), self.integration == "euler"
        for n in range(1, N):
            h = dts[n]
            w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
            # A^T e_z: the third row of A, the inertial "up" in the IMU frame
            v = np.stack(
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1
            )
            e = np.cross(a_unit[n], v)
            b = b - kI * h * e
            omega = gyr[n] - b + kP * e
            if euler:
                p = np.concatenate([np.zeros((K, 1)), omega], axis=-1)
                q = q + 0.5 * h * quat_multiply(q, p)
            else:
                q = quat_multiply(q, quat_exp(omega * h))
            q = q / np.linalg.norm(q, axis=-1, keepdims=True)
            Q[n], B[n] = q, b
            if progress is not None and n % 65536 == 0:
                progress(n)
        if single:
            return Q[:, 0], B[:, 0]
        return Q, B
