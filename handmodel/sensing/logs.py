"""Sensor logs: a documented CSV (and NPZ) format, strict readers, atomic writers.

**CSV.** Optional comment lines starting with ``#`` (``# key: value`` lines are kept as
metadata), then one header row, then one row per sample, comma separated. Every header
entry is ``name [unit]``. Columns:

=========================  ======================  ==================================
column                     units accepted          meaning
=========================  ======================  ==================================
``time``                   s, ms, us               sample time, strictly increasing
``current``                A, mA                   motor current
``force``                  N                       tendon force (instead of current)
``imu{j}_acc_{x,y,z}``     m/s^2, g                accelerometer of IMU j (specific
                                                   force: +9.81 up at rest)
``imu{j}_gyr_{x,y,z}``     rad/s, deg/s            gyroscope of IMU j
``theta{j}``               rad, deg                encoder: relative angle of phalanx j
``g_{x,y,z}``              m/s^2, g                gravity in the base frame
anything else              any                     kept as an extra column
=========================  ======================  ==================================

IMU 0 is on the base (optional), IMU j = 1..m on phalanx j, base to tip. A log needs
``time``, ``current`` or ``force``, and a posture: IMUs on every phalanx or ``theta``
for every phalanx. Values are converted to SI on reading. Every cell must be a finite
number, and the tendon force of every sample (``force``, or ``current`` times the
motor constant) >= 0: a tendon pulls (0, a slack tendon, is allowed).

**Coordinate logs.** A hand whose fingers share a coordinate (one motor across
fingers, ``hand.shared``: the Robotiq 2F-85/2F-140) is logged by its coordinates
instead of per-phalanx encoders or IMUs (:mod:`handmodel.sensing.coordinates`): one
column per coordinate of ``hand.coordinate_names``, named after it, e.g.
``finger_joint [rad]`` (units ``rad`` or ``deg``), beside ``time``, ``force`` or
``current`` and optionally ``g_{x,y,z}``; the same readers and checks apply.

A channel is named once: ``theta1`` and ``theta01`` (or ``imu1_acc_x`` and
``imu01_acc_x``) in one log are refused, naming both. Channel indices, columns and file
sizes are bounded (:class:`~handmodel.sensing.tables.TableLimits`).

**NPZ.** Two arrays: ``columns``, the header entries as strings (``"time [s]"``, ...),
and ``data``, an (N, C) float array; optionally ``meta``, an array of ``"key: value"``
strings. Same columns, same checks.

Readers reject a bad file with :class:`~handmodel.exceptions.LogFormatError` naming the
file, the column and the 1-based data row. Writers go through a temporary file and a
rename, so a failure never leaves a partial file. The table layer (headers, cells,
CSV and NPZ) is :mod:`handmodel.sensing.tables`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import LogFormatError
from .tables import DEFAULT_LIMITS, Table, TableLimits, read_table, write_table

_G0 = 9.80665
#: Accepted units per kind of column, with the factor to SI.
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "current": {"A": 1.0, "mA": 1e-3},
    "force": {"N": 1.0},
    "acc": {"m/s^2": 1.0, "g": _G0},
    "gyr": {"rad/s": 1.0, "deg/s": np.pi / 180},
    "angle": {"rad": 1.0, "deg": np.pi / 180},
}
_IMU = re.compile(r"^imu(\d+)_(acc|gyr)_([xyz])$")
_THETA = re.compile(r"^theta(\d+)$")


# ---------------------------------------------------------------------- sensor logs
@dataclass(frozen=True)
class Log:
    """A sensor log in SI units.

    Attributes:
        time: (N,) [s], strictly increasing.
        current: (N,) motor current [A], or ``None``.
        force: (N,) tendon force [N], or ``None``.
        imus: Indices of the IMUs present, sorted (0: base; j: phalanx j).
        acc: (N, len(imus), 3) [m/s^2] or ``None``.
        gyr: (N, len(imus), 3) [rad/s] or ``None``.
        theta: (N, m) relative phalanx angles [rad] from encoders, or ``None``.
        gravity: (N, 3) gravity in the base frame [m/s^2], or ``None``.
        extra: Other columns, ``{name: (N,)}``, values as written.
        extra_units: Their units.
        path: Where it came from.
        meta: ``# key: value`` lines.
    """

    time: np.ndarray
    current: np.ndarray | None = None
    force: np.ndarray | None = None
    imus: tuple[int, ...] = ()
    acc: np.ndarray | None = None
    gyr: np.ndarray | None = None
    theta: np.ndarray | None = None
    gravity: np.ndarray | None = None
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    extra_units: Mapping[str, str] = field(default_factory=dict)
    path: str = "<memory>"
    meta: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.time, float)
        if t.ndim != 1 or len(t) < 1:
            raise LogFormatError("time must be a 1-D array with samples", self.path, "time")
        self._check_effort(len(t))
        self._check_posture(len(t))
        self._check_finite()
        d = np.diff(t)
        if np.any(d <= 0):
            row = int(np.argmax(d <= 0)) + 2
            raise LogFormatError(
                f"time does not increase strictly ({t[row - 2]:.9g} s then {t[row - 1]:.9g} s)",
                self.path,
                column="time",
                row=row,
            )

    def _check_effort(self, N: int) -> None:
        """Motor current or tendon force, ``N`` samples each."""
        for name in ("current", "force"):
            v = getattr(self, name)
            if v is not None and np.shape(v) != (N,):
                raise LogFormatError(f"must have {N} samples", self.path, name)
        if self.current is None and self.force is None:
            raise LogFormatError(
                "no 'current [A]' or 'force [N]' column: the log needs the motor effort",
                self.path,
                column="current",
            )

    def _check_posture(self, N: int) -> None:
        """IMUs (accelerometer and gyroscope together) or encoders."""
        if (self.acc is None) != (self.gyr is None):
            raise LogFormatError("IMU accelerometer and gyroscope must come together", self.path)
        if self.acc is not None and np.shape(self.acc) != (N, len(self.imus), 3):
            raise LogFormatError("acc must have shape (N, IMUs, 3)", self.path)
        if self.acc is None and self.theta is None:
            raise LogFormatError(
                "no posture: give IMU columns imu{j}_acc_x ... or encoder columns theta{j}",
                self.path,
                column="theta1",
            )

    def _check_finite(self) -> None:
        """Every reading is a finite number; a bad one is named by column and row."""
        for header, values in self._columns():
            v = np.asarray(values, dtype=float)
            bad = ~np.isfinite(v)
            if np.any(bad):
                r = int(np.argmax(bad))
                raise LogFormatError(
                    f"value {v[r]} is not a finite number; repair or remove the sample",
                    self.path,
                    column=header.split(" [")[0],
                    row=r + 1,
                )

    @property
    def n_samples(self) -> int:
        return len(self.time)

    @property
    def base_imu(self) -> bool:
        """Whether IMU 0 (on the base) is present."""
        return 0 in self.imus

    def check_for(self, finger) -> None:
        """Check the log has a posture source for every phalanx of ``finger``.

        Raises:
            LogFormatError: Missing IMU or encoder columns (named).
        """
        self.check_phalanges(finger.m, f"the finger has {finger.m} phalanges")

    def check_phalanges(self, m: int, owner: str) -> None:
        """Check the log has a posture source (an encoder angle or an IMU) for each of
        ``m`` phalanges, and no more; ``owner`` starts the message (``"the finger has 3
        phalanges"``).

        Raises:
            LogFormatError: Missing or unexpected IMU or encoder columns (named).
        """
        if self.theta is not None:
            if self.theta.shape[1] != m:
                raise LogFormatError(
                    f"{owner} but the log has {self.theta.shape[1]} theta columns",
                    self.path,
                    column=f"theta{min(self.theta.shape[1], m) + 1}",
                )
            return
        phal = [j for j in self.imus if j > 0]
        want = list(range(1, m + 1))
        if phal != want:
            missing = sorted(set(want) - set(phal))
            extra = sorted(set(phal) - set(want))
            col = f"imu{missing[0]}_acc_x" if missing else f"imu{extra[0]}_acc_x"
            raise LogFormatError(
                f"{owner}: expected IMUs 1..{m} (and optionally 0 on the base); missing "
                f"{missing}, unexpected {extra}",
                self.path,
                column=col,
            )

    def tendon_force(self, motor=None) -> np.ndarray:
        """Tendon force [N]: the ``force`` column, else ``motor.force(current)``."""
        return tendon_force(self.force, self.current, motor, self.path)

    def header_and_data(self) -> tuple[list[str], np.ndarray]:
        """The log as CSV header entries and an (N, C) SI array."""
        cols = self._columns()
        return [c[0] for c in cols], np.column_stack([c[1] for c in cols])

    def _columns(self) -> list[tuple[str, np.ndarray]]:
        """``(header entry, (N,) SI values)`` of every column."""
        effort = [(h, v) for h, v in (("current [A]", self.current), ("force [N]", self.force))]
        extra = [(f"{n} [{self.extra_units.get(n, '-')}]", v) for n, v in self.extra.items()]
        cols = [
            ("time [s]", self.time),
            *((h, v) for h, v in effort if v is not None),
            *self._imu_columns(),
            *self._encoder_and_gravity_columns(),
            *extra,
        ]
        return cols

    def _encoder_and_gravity_columns(self) -> list[tuple[str, np.ndarray]]:
        """``theta{j}`` and ``g_{x,y,z}`` header entries and their (N,) SI values."""
        cols = []
        if self.theta is not None:
            cols += [(f"theta{j + 1} [rad]", v) for j, v in enumerate(self.theta.T)]
        if self.gravity is not None:
            cols += [(f"g_{axis} [m/s^2]", v) for axis, v in zip("xyz", self.gravity.T)]
        return cols

    def _imu_columns(self) -> list[tuple[str, np.ndarray]]:
        """``imu{j}_{acc,gyr}_{x,y,z}`` header entries and their (N,) SI values."""
        cols: list[tuple[str, np.ndarray]] = []
        if self.acc is None or self.gyr is None:  # no IMU readings
            return cols
        for k, j in enumerate(self.imus):
            for kind, arr, unit in (("acc", self.acc, "m/s^2"), ("gyr", self.gyr, "rad/s")):
                for a, axis in enumerate("xyz"):
                    cols.append((f"imu{j}_{kind}_{axis} [{unit}]", arr[:, k, a]))
        return cols


def _si(table: Table, name: str, kind: str) -> np.ndarray:
    unit = table.units[table.names.index(name)]
    factors = UNITS[kind]
    if unit not in factors:
        raise LogFormatError(
            f"unit [{unit}] is not accepted; use one of " + ", ".join(f"[{u}]" for u in factors),
            table.path,
            column=name,
        )
    return table.column(name) * factors[unit]


def read_log(path: str | os.PathLike, limits: TableLimits | None = None) -> Log:
    """Read a sensor log (CSV or NPZ, see the module docstring), converted to SI.

    Args:
        path: The file.
        limits: What the file may ask for (:class:`~handmodel.sensing.tables.TableLimits`);
            default :data:`~handmodel.sensing.tables.DEFAULT_LIMITS`.

    Raises:
        LogFormatError: Any departure from the format, naming column and row.
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    return log_from_table(read_table(path, limits), limits)


def log_from_table(table: Table, limits: TableLimits | None = None) -> Log:
    """The :class:`Log` of a parsed table (columns as :func:`read_log` reads them).

    Raises:
        LogFormatError: Any departure from the format, naming column and row.
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    names = table.names
    if "time" not in names:
        raise LogFormatError("missing column 'time [s]'", table.path, column="time")
    time = _si(table, "time", "time")
    current = _si(table, "current", "current") if "current" in names else None
    force = _si(table, "force", "force") if "force" in names else None
    imus, acc, gyr, imu_used = _imu_readings(table, limits.max_channel)
    theta, theta_used = _encoder_angles(table, limits.max_channel)
    gravity, gravity_used = _gravity(table)
    used = {"time", "current", "force", *imu_used, *theta_used, *gravity_used}
    extra = {n: table.column(n) for n in names if n not in used}
    extra_units = {n: table.units[names.index(n)] for n in extra}
    return Log(
        time=time,
        current=current,
        force=force,
        imus=imus,
        acc=acc,
        gyr=gyr,
        theta=theta,
        gravity=gravity,
        extra=extra,
        extra_units=extra_units,
        path=table.path,
        meta=dict(table.meta),
    )


def _channel(table: Table, name: str, digits: str, max_channel: int) -> int:
    """The channel index written ``digits`` in column ``name``, within the limit."""
    j = int(digits) if len(digits) <= 9 else max_channel + 1
    if j > max_channel:
        raise LogFormatError(
            f"channel index {digits} is above the limit of {max_channel}; pass "
            "limits=TableLimits(max_channel=...) to read_log to allow more",
            table.path,
            column=name,
        )
    return j


def _duplicate(table: Table, first: str, second: str) -> LogFormatError:
    return LogFormatError(
        f"columns {first!r} and {second!r} are the same channel; keep one",
        table.path,
        column=second,
    )


def _imu_readings(table: Table, max_channel: int = DEFAULT_LIMITS.max_channel):
    """IMU indices, (N, K, 3) accelerometer [m/s^2] and gyroscope [rad/s] readings
    (``None`` without IMUs) and the columns read."""
    imu_cols: dict[int, dict[tuple[str, str], str]] = {}
    for name in table.names:
        m = _IMU.match(name)
        if m:
            cols = imu_cols.setdefault(_channel(table, name, m.group(1), max_channel), {})
            key = (m.group(2), m.group(3))
            if key in cols:
                raise _duplicate(table, cols[key], name)
            cols[key] = name
    imus = tuple(sorted(imu_cols))
    if not imus:
        return imus, None, None, []
    N = len(table.data)
    out = {"acc": np.empty((N, len(imus), 3)), "gyr": np.empty((N, len(imus), 3))}
    for k, j in enumerate(imus):
        for kind, arr in out.items():
            for a, axis in enumerate("xyz"):
                col = imu_cols[j].get((kind, axis))
                if col is None:
                    raise LogFormatError(
                        f"IMU {j} is incomplete: missing column 'imu{j}_{kind}_{axis}'",
                        table.path,
                        column=f"imu{j}_{kind}_{axis}",
                    )
                arr[:, k, a] = _si(table, col, kind)
    used = [n for cols in imu_cols.values() for n in cols.values()]
    return imus, out["acc"], out["gyr"], used


def _encoder_angles(
    table: Table, max_channel: int = DEFAULT_LIMITS.max_channel
) -> tuple[np.ndarray | None, list[str]]:
    """(N, m) ``theta1..thetam`` [rad] (``None`` without) and the columns read."""
    thetas: dict[int, str] = {}
    for name in table.names:
        mt = _THETA.match(name)
        if mt:
            j = _channel(table, name, mt.group(1), max_channel)
            if j in thetas:
                raise _duplicate(table, thetas[j], name)
            thetas[j] = name
    if not thetas:
        return None, []
    want = list(range(1, max(thetas) + 1))
    missing = [j for j in want if j not in thetas]
    if missing or 0 in thetas:
        col = f"theta{missing[0]}" if missing else "theta0"
        raise LogFormatError(
            "encoder columns must be theta1..thetam (one per phalanx, base to tip)",
            table.path,
            column=col,
        )
    return np.column_stack([_si(table, thetas[j], "angle") for j in want]), list(thetas.values())


def _gravity(table: Table) -> tuple[np.ndarray | None, list[str]]:
    """(N, 3) gravity in the base frame [m/s^2] (``None`` without) and the columns read."""
    axes = ("g_x", "g_y", "g_z")
    gcols = [c for c in axes if c in table.names]
    if not gcols:
        return None, []
    if len(gcols) != 3:
        missing = next(c for c in axes if c not in table.names)
        raise LogFormatError("gravity needs g_x, g_y and g_z", table.path, column=missing)
    return np.column_stack([_si(table, c, "acc") for c in axes]), gcols


def write_log(path: str | os.PathLike, log: Log, meta: Mapping[str, object] | None = None):
    """Write a :class:`Log` (CSV, or NPZ for a ``.npz`` path) atomically, in SI units."""
    header, data = log.header_and_data()
    return write_table(path, header, data, {**dict(log.meta), **dict(meta or {})}, fmt="%.17g")


def tendon_force(force, current, motor, path, hint: str = "in the model file") -> np.ndarray:
    """Tendon force [N] of a log: its ``force`` column, else ``motor.force(current)``.

    A tendon pulls: a negative force (from the ``force`` column, or a negative current
    through the motor constant) is refused, naming its column and 1-based data row; a
    force of 0 (a slack tendon) is allowed.

    Raises:
        LogFormatError: Current only and no motor constant (``hint``: where to give it),
            or a negative tendon force.
    """
    if force is not None:
        f, column, unit = np.asarray(force, float), "force", "N"
    elif motor is None:
        raise LogFormatError(
            f"the log has motor current only: give the motor constant ([motor] alpha {hint})",
            path,
            column="current",
        )
    else:
        f, column, unit = np.asarray(motor.force(current), float), "current", "A"
    negative = f < 0
    if np.any(negative):
        s = int(np.argmax(negative))
        value = (force if force is not None else current)[s]
        made = "" if force is not None else f" (tendon force {f[s]:.6g} N)"
        raise LogFormatError(
            f"negative {column} {value:.6g} {unit}{made}: a tendon pulls and cannot push; "
            "every sample needs a tendon force >= 0 [N] (0: a slack tendon): clip the "
            "column at zero or drop that row",
            path,
            column=column,
            row=s + 1,
        )
    return f
