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

from ..exceptions import InputError, ParameterError
from .quaternion import gravity_quat, quat_exp, quat_multiply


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
                accelerometer sample, zero heading
                (:func:`~handmodel.sensing.quaternion.gravity_quat`).
            b0: (3,) or (K, 3) initial bias estimate [rad/s]; default zero.
            progress: Called with the number of samples done, every 65536 samples.

        Returns:
            quaternions (N, K, 4) (or (N, 4)) and bias estimates of the same leading shape
            with 3 columns [rad/s].

        Raises:
            InputError: Shapes disagree or a reading is not finite.
        """
        gyr, acc, dts, single = _readings(gyr, acc, dt)
        q, b = _initial_state(acc[0], q0, b0)
        Q, B = self._integrate(gyr, acc, dts, q, b, progress)
        if single:
            return Q[:, 0], B[:, 0]
        return Q, B

    def _integrate(
        self,
        gyr: np.ndarray,
        acc: np.ndarray,
        dts: np.ndarray,
        q: np.ndarray,
        b: np.ndarray,
        progress: Callable[[int], None] | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run eq. (27) over (N, K, 3) readings from the state ``q`` (K, 4), ``b`` (K, 3)."""
        N, K, _ = gyr.shape
        norms = np.linalg.norm(acc, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            a_unit = np.where(norms > 0, acc / np.where(norms > 0, norms, 1.0), 0.0)
        Q = np.empty((N, K, 4))
        B = np.empty((N, K, 3))
        Q[0], B[0] = q, b
        kP, kI, euler = float(self.k_P), float(self.k_I), self.integration == "euler"
        for n in range(1, N):
            h = dts[n]
            e = np.cross(a_unit[n], _up(q))
            b = b - kI * h * e
            omega = gyr[n] - b + kP * e
            if euler:  # A (I + [omega]_x h) in quaternion form: q + h/2 q (0, omega)
                p = np.concatenate([np.zeros((K, 1)), omega], axis=-1)
                q = q + 0.5 * h * quat_multiply(q, p)
            else:  # A exp([omega]_x h)
                q = quat_multiply(q, quat_exp(omega * h))
            q = q / np.linalg.norm(q, axis=-1, keepdims=True)
            Q[n], B[n] = q, b
            if progress is not None and n % 65536 == 0:
                progress(n)
        return Q, B


def _readings(gyr, acc, dt) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Checked (N, K, 3) readings, the (N,) sample periods and whether K was absent."""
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
    _check_readings(gyr, "gyr", single)
    _check_readings(acc, "acc", single)
    dts = np.broadcast_to(np.asarray(dt, dtype=float), gyr.shape[:1])
    if not np.all(np.isfinite(dts[1:])) or np.any(dts[1:] <= 0):
        raise InputError("dt must be positive and finite [s]", "dt")
    return gyr, acc, dts, single


def _check_readings(arr: np.ndarray, name: str, single: bool) -> None:
    """Raise :class:`InputError` naming the first non-finite reading by sample (and its
    1-based data row), IMU position along the K axis, and axis. Readings from a
    :class:`~handmodel.sensing.logs.Log` are checked earlier, by log column and row."""
    bad = ~np.isfinite(arr)
    if np.any(bad):
        n, k, a = (int(i) for i in np.argwhere(bad)[0])
        imu = "" if single else f", IMU {k} of {arr.shape[1]} given"
        raise InputError(
            f"{name} holds a non-finite value ({arr[n, k, a]}) at sample {n} (row {n + 1})"
            f"{imu}, axis {'xyz'[a]}; repair or remove that sample",
            name,
        )


def _initial_state(acc0: np.ndarray, q0, b0) -> tuple[np.ndarray, np.ndarray]:
    """Unit (K, 4) orientations and (K, 3) biases [rad/s] to start from."""
    K = len(acc0)
    q = gravity_quat(acc0) if q0 is None else np.broadcast_to(q0, (K, 4)).astype(float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    b = np.zeros((K, 3)) if b0 is None else np.broadcast_to(b0, (K, 3)).astype(float)
    return q, b


def _up(q: np.ndarray) -> np.ndarray:
    """``A^T e_z`` for (K, 4) quaternions: the third row of ``A``, the inertial "up" in
    the IMU frame."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)
