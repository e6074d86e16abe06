"""Synthetic sensors: the IMU readings and motor current a known motion produces.

From a joint trajectory ``q(t)`` the finger's kinematics give each body's orientation
``R_j`` and the position ``p_j`` of its IMU in the base frame (taken as inertial: the
base does not move). With the base frame turned by ``W`` in the inertial frame (z up,
so that gravity is ``g_base = W^T (0, 0, -|g|)``) and ``M_j`` the IMU's mounting:

* orientation ``A_j = W R_j M_j``;
* gyroscope: the body rate over each sample interval, ``log(A_{n-1}^T A_n) / dt_n``
  [rad/s] (so that integrating it reproduces the orientations exactly), plus a constant
  bias and white noise;
* accelerometer: the specific force ``(R_j M_j)^T (d^2 p_j / dt^2 - g_base)`` [m/s^2]
  (second differences of the positions), plus white noise.

:func:`free_closure` solves the quasi-static free closure ``r f = E(q) + G(q)`` for a
tendon-force profile, vectorised over samples, which gives calibration data with known
parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_batch, as_samples
from ..exceptions import InputError, SolverError
from .imu import base_orientation
from .quaternion import matrix_to_quat, quat_conjugate, quat_log, quat_multiply


@dataclass(frozen=True)
class SyntheticIMU:
    """Readings of the base IMU (index 0) and one IMU per phalanx.

    Attributes:
        time: (N,) sample times [s].
        acc: (N, m + 1, 3) accelerometer [m/s^2], IMU frame.
        gyr: (N, m + 1, 3) gyroscope [rad/s], IMU frame.
        orientations: (N, m + 1, 4) true orientations, IMU frame to inertial (z up).
        bias: (m + 1, 3) the gyroscope bias added [rad/s].
    """

    time: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    orientations: np.ndarray
    bias: np.ndarray


def imu_readings(
    finger,
    time,
    q,
    g=(0.0, 0.0, -9.81),
    *,
    acc_noise: float = 0.0,
    gyr_noise: float = 0.0,
    gyr_bias=0.0,
    mounting=None,
    points=None,
    linear_acceleration: bool = True,
    rng: np.random.Generator | int | None = None,
) -> SyntheticIMU:
    """IMU readings for a joint trajectory.

    Args:
        finger: The :class:`~handmodel.model.finger.Finger`.
        time: (N,) strictly increasing sample times [s] (N >= 3); the sample rate is
            whatever they say.
        q: (N, n) coordinates [rad] at those times.
        g: Gravity in the base frame [m/s^2].
        acc_noise: Standard deviation of accelerometer white noise [m/s^2].
        gyr_noise: Standard deviation of gyroscope white noise [rad/s].
        gyr_bias: Constant gyroscope bias [rad/s]: scalar, (3,) or (m + 1, 3).
        mounting: (m + 1, 3, 3) IMU-to-link rotations; default identity.
        points: (m, 3) IMU positions in the phalanx link frames [m]; default the
            phalanx midpoints. The base IMU sits at the base origin.
        linear_acceleration: Include the IMU's own acceleration (else gravity only).
        rng: Random generator or seed for the noise.

    Raises:
        InputError: Shapes, non-increasing time.
    """
    t = np.asarray(time, float)
    arr, _ = as_batch(q, finger.n, "q")
    dt = _intervals(t, len(arr))
    rng = np.random.default_rng(rng)
    pos, RM = _imu_poses(finger, arr, mounting, points)
    gb = np.asarray(g, float).reshape(3)
    A = quat_multiply(base_orientation(gb), matrix_to_quat(RM))
    gyr = _body_rates(A, dt)
    accel = _second_derivative(pos, t) if linear_acceleration else np.zeros_like(pos)
    acc = np.einsum("nkji,nkj->nki", RM, accel - gb)
    bias = np.broadcast_to(np.asarray(gyr_bias, float), (finger.m + 1, 3)).copy()
    gyr = gyr + bias
    if gyr_noise:
        gyr = gyr + rng.normal(0.0, gyr_noise, gyr.shape)
    if acc_noise:
        acc = acc + rng.normal(0.0, acc_noise, acc.shape)
    return SyntheticIMU(t, acc, gyr, A, bias)


def _intervals(t: np.ndarray, N: int) -> np.ndarray:
    """The (N - 1,) sample intervals [s] of (N,) strictly increasing times, N >= 3."""
    if t.shape != (N,) or N < 3:
        raise InputError(f"time must have shape ({N},) with N >= 3, got {t.shape}", "time")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError(f"time must increase strictly (sample {int(np.argmax(dt <= 0)) + 1})")
    return dt


def _imu_poses(finger, q: np.ndarray, mounting, points) -> tuple[np.ndarray, np.ndarray]:
    """IMU positions (N, m + 1, 3) [m] and IMU-to-base rotations (N, m + 1, 3, 3) along
    the (N, n) trajectory ``q``; the base IMU sits at the base origin."""
    N, m = len(q), finger.m
    origins, rotations, _ = finger.kinematics(q)
    R = np.concatenate([np.broadcast_to(np.eye(3), (N, 1, 3, 3)), rotations], axis=1)
    M = np.broadcast_to(np.eye(3), (m + 1, 3, 3)) if mounting is None else np.asarray(mounting)
    if M.shape != (m + 1, 3, 3):
        raise InputError(f"mounting must have shape ({m + 1}, 3, 3)", "mounting")
    pts = (
        np.array([p.midpoint for p in finger.phalanx_info])
        if points is None
        else np.asarray(points, float)
    )
    pos = np.zeros((N, m + 1, 3))
    pos[:, 1:] = origins + np.einsum("nkij,kj->nki", rotations, pts)
    return pos, np.einsum("nkij,kjl->nkil", R, M)


def _body_rates(A: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Body rates (N, K, 3) [rad/s] over each interval of the (N, K, 4) orientations
    ``A``: ``log(A_{n-1}^T A_n) / dt_n``; the first sample repeats the second."""
    gyr = np.empty((*A.shape[:-1], 3))
    gyr[1:] = quat_log(quat_multiply(quat_conjugate(A[:-1]), A[1:])) / dt[:, None, None]
    gyr[0] = gyr[1]
    return gyr


def _second_derivative(pos: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Second time derivative of (N, ...) positions [m/s^2], second-order differences."""
    vel = np.gradient(pos, t, axis=0, edge_order=2)
    return np.gradient(vel, t, axis=0, edge_order=2)


def motor_current(f, motor, noise: float = 0.0, rng=None) -> np.ndarray:
    """Motor current [A] that produces tendon force ``f`` [N], plus white noise [A]."""
    i = np.asarray(motor.current(f), float)
    if noise:
        i = i + np.random.default_rng(rng).normal(0.0, noise, i.shape)
    return i


def free_closure(
    finger, elastic, transmission, f, g=(0.0, 0.0, -9.81), tol: float = 1e-13
) -> np.ndarray:
    """Postures of a free closure: ``r f = E(q) + G(q)`` for each tendon force.

    Solved per joint by bisection on ``E_i(q_i) = r_i f - G_i(q)`` (the fields here are
    diagonal and increasing over the joint range), iterating on the weak coupling through
    ``G``, vectorised over samples.

    Args:
        finger: The finger.
        elastic: A diagonal elastic field (``SoftHandLigament``, ``LinearSpring``).
        transmission: Moment arms r [m] (array or ``Transmission``).
        f: (N,) tendon forces [N].
        g: Gravity in the base frame [m/s^2] (``None``: none).
        tol: Torque tolerance [N m].

    Returns:
        (N, n) coordinates [rad].

    Raises:
        SolverError: A force outside the range the joints can balance within their
            limits (the sample is named).
    """
    r = np.asarray(getattr(transmission, "r", transmission), float)
    fs = as_samples(f, np.size(f), "f")
    N, n = len(fs), finger.n
    lo = np.where(np.isfinite(finger.lower), finger.lower, -np.pi)
    hi = np.where(np.isfinite(finger.upper), finger.upper, np.pi)
    target = fs[:, None] * r
    G = np.zeros((N, n))
    q = np.zeros((N, n))
    for _ in range(60):
        rhs = target - G
        a = np.broadcast_to(lo, (N, n)).copy()
        b = np.broadcast_to(hi, (N, n)).copy()
        Ea, Eb = elastic.torque(a), elastic.torque(b)
        bad = (rhs < Ea - tol) | (rhs > Eb + tol)
        if np.any(bad):
            s, i = (int(v) for v in np.argwhere(bad)[0])
            raise SolverError(
                f"tendon force f[{s}] = {fs[s]:.6g} N cannot be balanced by coordinate "
                f"{finger.coordinate_names[i]!r} within its limits [{lo[i]:.4g}, {hi[i]:.4g}] "
                "rad (free closure needs E(lower) <= r f - G <= E(upper)); use a force range "
                "the joints can hold"
            )
        for _ in range(64):  # bisection to double precision on [lo, hi]
            mid = 0.5 * (a + b)
            above = elastic.torque(mid) > rhs
            b = np.where(above, mid, b)
            a = np.where(above, a, mid)
        q_new = 0.5 * (a + b)
        if g is None:
            return q_new
        G_new = finger.gravity(q_new, g)
        done = np.max(np.abs(q_new - q)) < 1e-15 or np.max(np.abs(G_new - G)) < tol * 1e-3
        q, G = q_new, G_new
        if done:
            break
    res = target - elastic.torque(q) - finger.gravity(q, g)
    worst = float(np.max(np.abs(res)))
    if worst > 1e3 * tol:
        raise SolverError(f"free closure did not converge: torque residual {worst:.3e} N m")
    return q


def synthetic_log(
    finger,
    time,
    q,
    f,
    g=(0.0, 0.0, -9.81),
    *,
    motor=None,
    imus: bool = True,
    base_imu: bool = True,
    encoders: bool = False,
    current_noise: float = 0.0,
    extra=None,
    rng=None,
    **imu_options,
):
    """A :class:`~handmodel.sensing.logs.Log` of a known motion.

    Args:
        finger: The finger.
        time: (N,) sample times [s].
        q: (N, n) true coordinates [rad].
        f: (N,) true tendon force [N].
        g: Gravity in the base frame [m/s^2].
        motor: If given, log the motor current (``motor.current(f)`` plus
            ``current_noise`` [A]) instead of the force.
        imus: Log IMU readings (see :func:`imu_readings` for ``**imu_options``).
        base_imu: Include IMU 0 on the base.
        encoders: Log the true relative angles as ``theta`` columns.
        extra: ``{name: ((N,) values, unit)}`` extra columns (ground truth, ...).
        rng: Random generator or seed.
    """
    from .logs import Log

    rng = np.random.default_rng(rng)
    t = np.asarray(time, float)
    fs = as_samples(f, len(t), "f")
    kwargs: dict[str, Any] = {}  # Log's optional columns
    if motor is not None:
        kwargs["current"] = motor_current(fs, motor, current_noise, rng)
    else:
        kwargs["force"] = fs
    if imus:
        s = imu_readings(finger, t, q, g, rng=rng, **imu_options)
        keep = slice(0, None) if base_imu else slice(1, None)
        kwargs.update(
            acc=s.acc[:, keep],
            gyr=s.gyr[:, keep],
            imus=tuple(range(0 if base_imu else 1, finger.m + 1)),
        )
    if encoders:
        kwargs["theta"] = finger.relative_angles(q)
    extra = dict(extra or {})
    return Log(
        time=t,
        extra={k: np.asarray(v[0], float) for k, v in extra.items()},
        extra_units={k: v[1] for k, v in extra.items()},
        **kwargs,
    )


def loaded_trajectory(finger, elastic, transmission, f, forces, g=(0.0, 0.0, -9.81), q0=None):
    """Quasi-static postures under tendon force and known contact forces.

    Solves ``r f_i - E(q_i) - G(q_i) = J_r^T(q_i) lambda_i`` per sample (scipy least
    squares, each sample started from the previous posture; see
    :func:`handmodel.sim.quasistatic.equilibrium`).

    Args:
        f: (N,) tendon force [N].
        forces: (N, m) normal force each phalanx exerts on the object [N].
        g: Gravity in the base frame [m/s^2].
        q0: Starting guess for the first sample [rad].

    Returns:
        (N, n) postures [rad].

    Raises:
        SolverError: No equilibrium within the joint limits at some sample.
    """
    from ..sim.quasistatic import equilibrium

    r = np.asarray(getattr(transmission, "r", transmission), float)
    fs = as_samples(f, np.size(f), "f")
    lam, _ = as_batch(forces, finger.m, "forces")
    if len(lam) != len(fs):
        raise InputError(f"forces has {len(lam)} rows, f has {len(fs)}", "forces")
    out = np.empty((len(fs), finger.n))
    guess = q0
    for s in range(len(fs)):
        try:
            guess = equilibrium(finger, elastic, r, fs[s], lam[s], g, q0=guess)
        except SolverError as e:
            raise SolverError(f"sample {s}: {e}") from e
        out[s] = guess
    return out
