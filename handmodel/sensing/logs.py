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
number.

**NPZ.** Two arrays: ``columns``, the header entries as strings (``"time [s]"``, ...),
and ``data``, an (N, C) float array; optionally ``meta``, an array of ``"key: value"``
strings. Same columns, same checks.

Readers reject a bad file with :class:`~handmodel.exceptions.LogFormatError` naming the
file, the column and the 1-based data row. Writers go through a temporary file and a
rename, so a failure never leaves a partial file.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..exceptions import LogFormatError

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
_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*\[\s*([^\[\]]*?)\s*\]\s*$")
_IMU = re.compile(r"^imu(\d+)_(acc|gyr)_([xyz])$")
_THETA = re.compile(r"^theta(\d+)$")


# ---------------------------------------------------------------------- generic tables
@dataclass(frozen=True)
class Table:
    """A parsed file: column names, units (as written), SI data, metadata."""

    path: str
    names: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray
    meta: Mapping[str, str] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]


def _parse_header(entries: Sequence[str], path: str) -> tuple[list[str], list[str]]:
    names, units = [], []
    for k, entry in enumerate(entries):
        m = _HEADER.match(entry)
        if not m:
            raise LogFormatError(
                f"header entry {k + 1} ({entry.strip()!r}) must be 'name [unit]', e.g. 'time [s]'",
                path,
                column=entry.strip() or f"#{k + 1}",
            )
        name, unit = m.group(1), m.group(2)
        if name in names:
            raise LogFormatError("duplicate column", path, column=name)
        names.append(name)
        units.append(unit)
    return names, units


def _check_cells(data: np.ndarray, names: Sequence[str], path: str) -> None:
    bad = ~np.isfinite(data)
    if np.any(bad):
        r, c = np.argwhere(bad)[0]
        raise LogFormatError(
            f"value {data[r, c]} is not a finite number; repair or remove the sample",
            path,
            column=names[c],
            row=int(r) + 1,
        )


def _locate_bad_cell(lines: list[str], first: int, names: Sequence[str], path: str):
    for k, line in enumerate(lines[first:]):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cells = line.rstrip("\r\n").split(",")
        row = k + 1
        if len(cells) != len(names):
            raise LogFormatError(
                f"has {len(cells)} fields, the header has {len(names)} (line {first + k + 1})",
                path,
                row=row,
            )
        for c, cell in enumerate(cells):
            try:
                float(cell)
            except ValueError:
                raise LogFormatError(
                    f"{cell.strip()!r} is not a number (line {first + k + 1})",
                    path,
                    column=names[c],
                    row=row,
                ) from None
    raise LogFormatError("cannot be parsed as numbers", path)  # pragma: no cover


def read_table(path: str | os.PathLike) -> Table:
    """Read a CSV or NPZ table with ``name [unit]`` headers; values as written.

    Raises:
        LogFormatError: Missing file, bad header, non-numeric or non-finite cell, ragged
            row (naming column and row).
    """
    p = Path(path)
    where = str(p)
    if not p.is_file():
        raise LogFormatError("no such file", where)
    if p.suffix.lower() == ".npz":
        return _read_npz(p)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise LogFormatError(f"cannot read: {e}", where) from e
    lines = text.splitlines(keepends=True)
    meta: dict[str, str] = {}
    k = 0
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        body = lines[k].lstrip().lstrip("#").strip()
        if ":" in body:
            key, value = body.split(":", 1)
            meta[key.strip()] = value.strip()
        k += 1
    if k == len(lines):
        raise LogFormatError("no header row (expected e.g. 'time [s],current [A],...')", where)
    names, units = _parse_header(lines[k].rstrip("\r\n").split(","), where)
    body_text = "".join(lines[k + 1 :])
    if not body_text.strip():
        raise LogFormatError("has a header but no data rows", where)
    try:
        data = np.loadtxt(
            io.StringIO(body_text), delimiter=",", comments="#", ndmin=2, dtype=float
        )
    except ValueError:
        _locate_bad_cell(lines, k + 1, names, where)
        raise  # pragma: no cover
    if data.shape[1] != len(names):
        _locate_bad_cell(lines, k + 1, names, where)
    _check_cells(data, names, where)
    return Table(where, tuple(names), tuple(units), data, meta)


def _read_npz(p: Path) -> Table:
    where = str(p)
    try:
        with np.load(p, allow_pickle=False) as z:
            if "columns" not in z or "data" not in z:
                raise LogFormatError(
                    "an NPZ log needs arrays 'columns' (header strings) and 'data' (N, C)",
                    where,
                )
            header = [str(s) for s in z["columns"]]
            data = np.asarray(z["data"], dtype=float)
            meta_lines = [str(s) for s in z["meta"]] if "meta" in z else []
    except (OSError, ValueError) as e:
        raise LogFormatError(f"cannot read NPZ: {e}", where) from e
    names, units = _parse_header(header, where)
    if data.ndim != 2 or data.shape[1] != len(names) or len(data) == 0:
        raise LogFormatError(
            f"'data' must have shape (N >= 1, {len(names)}), got {data.shape}", where
        )
    _check_cells(data, names, where)
    meta = dict(s.split(":", 1) for s in meta_lines if ":" in s)
    return Table(
        where, tuple(names), tuple(units), data, {k.strip(): v.strip() for k, v in meta.items()}
    )


def write_table(
    path: str | os.PathLike,
    header: Sequence[str],
    data,
    meta: Mapping[str, object] | None = None,
    fmt: str = "%.10g",
) -> Path:
    """Write ``data`` (N, C) under ``header`` (``"name [unit]"`` entries) atomically, as
    CSV or, for a ``.npz`` path, NPZ."""
    p = Path(path)
    arr = np.asarray(data, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != len(header):
        raise LogFormatError(
            f"data has shape {arr.shape} but the header has {len(header)} columns", str(p)
        )
    meta_lines = [f"{k}: {v}" for k, v in (meta or {}).items()]
    if p.suffix.lower() == ".npz":

        def write(fh):
            np.savez(fh, columns=np.array(header), data=arr, meta=np.array(meta_lines, dtype=str))

    else:

        def write(fh):
            txt = io.StringIO()
            for line in meta_lines:
                txt.write(f"# {line}\n")
            txt.write(",".join(header) + "\n")
            np.savetxt(txt, arr, delimiter=",", fmt=fmt)
            fh.write(txt.getvalue().encode("utf-8"))

    return atomic_write(p, write)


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
        N = len(t)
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
        d = np.diff(t)
        if np.any(d <= 0):
            row = int(np.argmax(d <= 0)) + 2
            raise LogFormatError(
                f"time does not increase strictly ({t[row - 2]:.9g} s then {t[row - 1]:.9g} s)",
                self.path,
                column="time",
                row=row,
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
        m = finger.m
        if self.theta is not None:
            if self.theta.shape[1] != m:
                raise LogFormatError(
                    f"the finger has {m} phalanges but the log has {self.theta.shape[1]} "
                    "theta columns",
                    self.path,
                    column=f"theta{self.theta.shape[1] + 1}",
                )
            return
        phal = [j for j in self.imus if j > 0]
        want = list(range(1, m + 1))
        if phal != want:
            missing = sorted(set(want) - set(phal))
            extra = sorted(set(phal) - set(want))
            col = f"imu{missing[0]}_acc_x" if missing else f"imu{extra[0]}_acc_x"
            raise LogFormatError(
                f"the finger has {m} phalanges: expected IMUs 1..{m} (and optionally 0 on "
                f"the base); missing {missing}, unexpected {extra}",
                self.path,
                column=col,
            )

    def tendon_force(self, motor=None) -> np.ndarray:
        """Tendon force [N]: the ``force`` column, else ``motor.force(current)``."""
        if self.force is not None:
            return self.force
        if motor is None:
            raise LogFormatError(
                "the log has motor current only: give the motor constant ([motor] alpha "
                "in the model file)",
                self.path,
                column="current",
            )
        return np.asarray(motor.force(self.current), float)

    def header_and_data(self) -> tuple[list[str], np.ndarray]:
        """The log as CSV header entries and an (N, C) SI array."""
        cols: list[tuple[str, np.ndarray]] = [("time [s]", self.time)]
        if self.current is not None:
            cols.append(("current [A]", self.current))
        if self.force is not None:
            cols.append(("force [N]", self.force))
        for k, j in enumerate(self.imus):
            for kind, arr, unit in (("acc", self.acc, "m/s^2"), ("gyr", self.gyr, "rad/s")):
                for a, axis in enumerate("xyz"):
                    cols.append((f"imu{j}_{kind}_{axis} [{unit}]", arr[:, k, a]))
        if self.theta is not None:
            for j in range(self.theta.shape[1]):
                cols.append((f"theta{j + 1} [rad]", self.theta[:, j]))
        if self.gravity is not None:
            for a, axis in enumerate("xyz"):
                cols.append((f"g_{axis} [m/s^2]", self.gravity[:, a]))
        for name, v in self.extra.items():
            cols.append((f"{name} [{self.extra_units.get(name, '-')}]", v))
        return [c[0] for c in cols], np.column_stack([c[1] for c in cols])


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


def read_log(path: str | os.PathLike) -> Log:
    """Read a sensor log (CSV or NPZ, see the module docstring), converted to SI.

    Raises:
        LogFormatError: Any departure from the format, naming column and row.
    """
    table = read_table(path)
    names = table.names
    if "time" not in names:
        raise LogFormatError("missing column 'time [s]'", table.path, column="time")
    time = _si(table, "time", "time")
    current = _si(table, "current", "current") if "current" in names else None
    force = _si(table, "force", "force") if "force" in names else None
    imu_cols: dict[int, dict[tuple[str, str], str]] = {}
    thetas: dict[int, str] = {}
    used = {"time", "current", "force"}
    for name in names:
        m = _IMU.match(name)
        if m:
            imu_cols.setdefault(int(m.group(1)), {})[(m.group(2), m.group(3))] = name
            used.add(name)
        mt = _THETA.match(name)
        if mt:
            thetas[int(mt.group(1))] = name
            used.add(name)
    imus = tuple(sorted(imu_cols))
    acc = gyr = None
    if imus:
        N = len(time)
        acc = np.empty((N, len(imus), 3))
        gyr = np.empty((N, len(imus), 3))
        for k, j in enumerate(imus):
            for kind, arr in (("acc", acc), ("gyr", gyr)):
                for a, axis in enumerate("xyz"):
                    col = imu_cols[j].get((kind, axis))
                    if col is None:
                        raise LogFormatError(
                            f"IMU {j} is incomplete: missing column 'imu{j}_{kind}_{axis}'",
                            table.path,
                            column=f"imu{j}_{kind}_{axis}",
                        )
                    arr[:, k, a] = _si(table, col, kind)
    theta = None
    if thetas:
        want = list(range(1, max(thetas) + 1))
        missing = [j for j in want if j not in thetas]
        if missing or 0 in thetas:
            col = f"theta{missing[0]}" if missing else "theta0"
            raise LogFormatError(
                "encoder columns must be theta1..thetam (one per phalanx, base to tip)",
                table.path,
                column=col,
            )
        theta = np.column_stack([_si(table, thetas[j], "angle") for j in want])
    gravity = None
    gcols = [c for c in ("g_x", "g_y", "g_z") if c in names]
    if gcols:
        if len(gcols) != 3:
            missing = next(c for c in ("g_x", "g_y", "g_z") if c not in names)
            raise LogFormatError("gravity needs g_x, g_y and g_z", table.path, column=missing)
        gravity = np.column_stack([_si(table, c, "acc") for c in ("g_x", "g_y", "g_z")])
        used.update(gcols)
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


def write_log(path: str | os.PathLike, log: Log, meta: Mapping[str, object] | None = None):
    """Write a :class:`Log` (CSV, or NPZ for a ``.npz`` path) atomically, in SI units."""
    header, data = log.header_and_data()
    return write_table(path, header, data, {**dict(log.meta), **dict(meta or {})}, fmt="%.17g")
