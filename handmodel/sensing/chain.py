"""The sensing chain: a log's raw readings to what the estimator needs.

IMUs (or encoders) give the posture ``q`` and gravity in the base frame ``g``; the motor
current gives the tendon force ``f = alpha_M i``. :func:`measurements` runs the whole
chain on a :class:`~handmodel.sensing.logs.Log`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import filters as _filters
from .imu import joint_angles


@dataclass(frozen=True)
class Measurements:
    """What the sensing chain recovered from a log.

    Attributes:
        time: (N,) [s].
        q: (N, n) coordinates [rad].
        theta: (N, m) relative phalanx angles [rad].
        f: (N,) tendon force [N].
        g: (N, 3) gravity in the base frame [m/s^2].
        source: ``"imu:<filter>"`` or ``"encoders"``.
    """

    time: np.ndarray
    q: np.ndarray
    theta: np.ndarray
    f: np.ndarray
    g: np.ndarray
    source: str


def measurements(
    finger,
    log,
    *,
    motor=None,
    g_base=(0.0, 0.0, -9.81),
    filter: str = _filters.DEFAULT_FILTER,
    mounting=None,
    initial_posture=None,
    progress=None,
) -> Measurements:
    """Posture, tendon force and gravity for every sample of a log.

    Args:
        finger: The finger.
        log: A :class:`~handmodel.sensing.logs.Log`.
        motor: :class:`~handmodel.terms.transmission.Motor` for logs with current only.
        g_base: Gravity in the base frame [m/s^2] when the log has neither ``g_*``
            columns nor a base IMU.
        filter: Orientation filter (``"vqf"``, ``"mahony"``, ``"ahrs"``).
        mounting: IMU-to-link rotations, see :func:`~handmodel.sensing.imu.joint_angles`.
        initial_posture: Coordinates at the first sample [rad] (heading alignment).
        progress: Callback for long filter runs.

    Raises:
        LogFormatError: The log lacks a posture source or the motor effort.
    """
    log.check_for(finger)
    f = log.tendon_force(motor)
    N = log.n_samples
    if log.theta is not None:
        theta = log.theta
        q = finger.from_relative_angles(theta)
        g = np.broadcast_to(np.asarray(g_base, float), (N, 3)).copy()
        source = "encoders"
    else:
        Q = _filters.orientations(log.time, log.gyr, log.acc, filter, progress=progress)
        post = joint_angles(
            finger,
            Q,
            base=log.base_imu,
            g_base=g_base,
            mounting=mounting,
            initial_posture=initial_posture,
        )
        theta, q, g = post.theta, post.q, post.gravity
        source = f"imu:{filter}"
    if log.gravity is not None:
        g = log.gravity
    return Measurements(log.time, q, theta, np.asarray(f, float), g, source)
