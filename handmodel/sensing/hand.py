"""The sensing chain on several fingers at once: a whole hand's log.

A hand's log numbers its phalanges across the hand, fingers in order (those of
``hand.fingers``): encoder ``theta{j}`` and IMU ``imu{j}`` for ``j = 1..m`` over every
phalanx of every finger, ``imu0`` on the palm (optional, shared by every finger). Each
finger's part of the log is run through :func:`handmodel.sensing.chain.measurements` as a
one-finger log, and the results are concatenated (coordinates and angles in finger order).
A single finger is the one-finger case: the log is its own.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from .chain import Measurements
from .chain import measurements as finger_measurements

__all__ = ["finger_log", "measurements"]


def finger_log(log, start: int, m: int):
    """The part of a hand's log for the finger whose phalanges are ``start+1 .. start+m``
    of the hand, renumbered ``1 .. m`` (the palm's ``imu0`` kept)."""
    if log.theta is not None:
        return dataclasses.replace(log, theta=log.theta[:, start : start + m])
    keep = [k for k, j in enumerate(log.imus) if j == 0 or start < j <= start + m]
    imus = tuple(0 if log.imus[k] == 0 else log.imus[k] - start for k in keep)
    return dataclasses.replace(log, imus=imus, acc=log.acc[:, keep], gyr=log.gyr[:, keep])


def _check_hand_log(fingers: Mapping, log) -> None:
    """The log has a posture source for every phalanx of the hand, and no more."""
    m = sum(f.m for f in fingers.values())
    order = ", ".join(f"{k} {f.m}" for k, f in fingers.items())
    log.check_phalanges(m, f"the model has {m} phalanges ({order}, in this order)")


def measurements(fingers: Mapping, log, **kwargs) -> Measurements:
    """Posture, tendon force and gravity of every finger for every sample of a log.

    Args:
        fingers: ``{name: Finger}``, in the order the log numbers their phalanges.
        log: A :class:`~handmodel.sensing.logs.Log`.
        **kwargs: Passed to :func:`handmodel.sensing.chain.measurements` (``motor``,
            ``g_base``, ``filter``, ``progress``, ...), for every finger.

    Returns:
        :class:`Measurements` with ``q`` (N, n) and ``theta`` (N, m) concatenated in
        finger order; ``g`` is the first finger's (every finger's base frame is the
        model's root).

    Raises:
        LogFormatError: The log lacks a posture source for some phalanx, has more than
            the model, or lacks the motor effort.
    """
    if len(fingers) == 1:
        (finger,) = fingers.values()
        return finger_measurements(finger, log, **kwargs)
    _check_hand_log(fingers, log)
    parts, start = [], 0
    for f in fingers.values():
        parts.append(finger_measurements(f, finger_log(log, start, f.m), **kwargs))
        start += f.m
    first = parts[0]
    return Measurements(
        first.time,
        np.concatenate([p.q for p in parts], axis=1),
        np.concatenate([p.theta for p in parts], axis=1),
        first.f,
        first.g,
        first.source,
    )
