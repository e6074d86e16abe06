"""Logs of a hand's coordinates: one column per independent coordinate.

A hand whose fingers share coordinates (one motor across fingers,
:attr:`Hand.shared <handmodel.model.hand.Hand.shared>`) is logged by its coordinates,
each once, not by per-phalanx encoders: the columns are the hand's coordinate names
(``hand.coordinate_names``, e.g. ``finger_joint [rad]`` on a Robotiq 2F-85) beside
``time``, the motor effort (``force [N]``, or ``current [A]`` with the model's motor
constant) and optionally gravity in the base frame (``g_x``, ``g_y``, ``g_z``), with the
units of :mod:`handmodel.sensing.logs` (coordinates in ``rad`` or ``deg``). Other columns
are ignored. The same CSV and NPZ readers and checks apply
(:func:`handmodel.sensing.tables.read_table`): every cell a finite number, time strictly
increasing.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import LogFormatError
from .logs import UNITS, tendon_force
from .tables import Table, TableLimits, read_table

__all__ = ["CoordinateLog", "coordinate_log", "read_coordinate_log"]

#: Columns a coordinate log reads besides the coordinates (no coordinate may be named so).
RESERVED = ("time", "force", "current", "g_x", "g_y", "g_z")


@dataclass(frozen=True)
class CoordinateLog:
    """A log of a hand's coordinates in SI units.

    Attributes:
        time: (N,) [s], strictly increasing.
        q: (N, n) the hand's coordinates [rad], columns in ``names`` order.
        names: The coordinates, ``hand.coordinate_names``.
        force: (N,) tendon (motor) force [N], or ``None``.
        current: (N,) motor current [A], or ``None``.
        gravity: (N, 3) gravity in the base frame [m/s^2], or ``None``.
        path: Where it came from.
        meta: ``# key: value`` lines.
    """

    time: np.ndarray
    q: np.ndarray
    names: tuple[str, ...]
    force: np.ndarray | None = None
    current: np.ndarray | None = None
    gravity: np.ndarray | None = None
    path: str = "<memory>"
    meta: Mapping[str, str] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.time)

    def tendon_force(self, motor=None) -> np.ndarray:
        """Tendon force [N]: the ``force`` column, else ``motor.force(current)``.

        Raises:
            LogFormatError: Current only and no motor constant.
        """
        return tendon_force(
            self.force, self.current, motor, self.path, "in the model file, or --alpha"
        )


def _si(table: Table, name: str, kind: str) -> np.ndarray:
    unit = table.units[table.names.index(name)]
    if unit not in UNITS[kind]:
        raise LogFormatError(
            f"unit [{unit}] is not accepted; use one of "
            + ", ".join(f"[{u}]" for u in UNITS[kind]),
            table.path,
            column=name,
        )
    return table.column(name) * UNITS[kind][unit]


def coordinate_log(table: Table, names: Sequence[str]) -> CoordinateLog:
    """The :class:`CoordinateLog` of a parsed table for the coordinates ``names``.

    Raises:
        LogFormatError: A coordinate, ``time`` or the motor effort is missing (every
            missing coordinate column named), a unit is not accepted, gravity is
            incomplete, or time does not increase strictly.
    """
    names = tuple(names)
    clash = [c for c in names if c in RESERVED]
    if clash:
        raise LogFormatError(
            f"the hand has a coordinate named {clash[0]!r}, which is also a log column; "
            "rename the joint in the URDF",
            table.path,
            clash[0],
        )
    if "time" not in table.names:
        raise LogFormatError("missing column 'time [s]'", table.path, column="time")
    missing = [c for c in names if c not in table.names]
    if missing:
        posture = [c for c in table.names if c.startswith(("theta", "imu"))]
        hint = (
            f" (it has per-phalanx columns {', '.join(posture[:3])}...: a hand whose fingers "
            "share coordinates is logged by its coordinates, each once)"
            if posture
            else ""
        )
        raise LogFormatError(
            "missing coordinate column(s) "
            + ", ".join(f"'{c} [rad]'" for c in missing)
            + f"; the hand's coordinates are {', '.join(names)} (one column each, [rad] "
            f"or [deg]){hint}",
            table.path,
            column=missing[0],
        )
    if "force" not in table.names and "current" not in table.names:
        raise LogFormatError(
            "no 'current [A]' or 'force [N]' column: the log needs the motor effort",
            table.path,
            column="force",
        )
    time = _si(table, "time", "time")
    d = np.diff(time)
    if np.any(d <= 0):
        row = int(np.argmax(d <= 0)) + 2
        raise LogFormatError("time does not increase strictly", table.path, "time", row=row)
    axes = ("g_x", "g_y", "g_z")
    have = [c for c in axes if c in table.names]
    if have and len(have) != 3:
        gap = next(c for c in axes if c not in table.names)
        raise LogFormatError("gravity needs g_x, g_y and g_z", table.path, column=gap)
    n_q = np.column_stack([_si(table, c, "angle") for c in names]) if names else None
    return CoordinateLog(
        time=time,
        q=np.zeros((len(time), 0)) if n_q is None else n_q,
        names=names,
        force=_si(table, "force", "force") if "force" in table.names else None,
        current=_si(table, "current", "current") if "current" in table.names else None,
        gravity=np.column_stack([_si(table, c, "acc") for c in axes]) if have else None,
        path=table.path,
        meta=dict(table.meta),
    )


def read_coordinate_log(
    path: str | os.PathLike, names: Sequence[str], limits: TableLimits | None = None
) -> CoordinateLog:
    """Read a coordinate log (CSV or NPZ, see the module docstring), converted to SI.

    Args:
        path: The file.
        names: The hand's coordinates (``hand.coordinate_names``).
        limits: What the file may ask for; default
            :data:`~handmodel.sensing.tables.DEFAULT_LIMITS`.

    Raises:
        LogFormatError: Any departure from the format, naming the column and row.
    """
    return coordinate_log(read_table(path, limits), names)
