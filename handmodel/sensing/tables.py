"""Tables of samples with ``name [unit]`` headers, as CSV or NPZ: strict readers, atomic
writers. The sensor-log format (:mod:`handmodel.sensing.logs`) is such a table.

**CSV.** Optional comment lines starting with ``#`` (``# key: value`` lines are kept as
metadata), then one header row, then one row per sample, comma separated. Every header
entry is ``name [unit]``. Every cell must be a finite number (a reader asked with
``finite=False`` also takes ``nan`` and ``inf``, which a results file writes for flagged
samples).

**NPZ.** Two arrays: ``columns``, the header entries as strings (``"time [s]"``, ...),
and ``data``, an (N, C) float array; optionally ``meta``, an array of ``"key: value"``
strings. Same checks.

Readers reject a bad file with :class:`~handmodel.exceptions.LogFormatError` naming the
file, the column and the 1-based data row. A CSV may start with a UTF-8 byte-order mark;
cells are ASCII decimal numbers (``1.5``, ``-2e-3``; not ``1_000`` nor other scripts'
digits); empty lines are skipped, a line of blanks only is refused. Writers go through a
temporary file and a rename, so a failure never leaves a partial file.

**Limits.** What a file may ask for is bounded before it is read (:class:`TableLimits`,
defaults :data:`DEFAULT_LIMITS`): its size on disk (CSV) or decompressed (NPZ, from the
archive's directory), its columns, its cells, and the channel indices of a log
(``theta{j}``, ``imu{j}``). Pass ``limits=TableLimits(...)`` to the readers to allow more.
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
from ..exceptions import LogFormatError, ParameterError
from ._npz import npz_arrays

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*\[\s*([^\[\]]*?)\s*\]\s*$")
#: A cell as the CSV reader accepts it: an ASCII decimal number, inf or nan.
_NUMBER = re.compile(
    r"^[ \t]*(?:[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:inf|infinity|nan))[ \t]*$",
    re.ASCII | re.IGNORECASE,
)


@dataclass(frozen=True)
class TableLimits:
    """What a table file may ask for, checked before its data is read.

    Attributes:
        max_bytes: Largest file [bytes]: on disk for a CSV, decompressed for an NPZ.
        max_columns: Most columns.
        max_cells: Most cells (rows x columns).
        max_channel: Largest channel index of a log column (``theta{j}``, ``imu{j}_...``).

    Raises:
        ParameterError: A limit that is not a positive integer.
    """

    max_bytes: int = 2**31
    max_columns: int = 4096
    max_cells: int = 2**28
    max_channel: int = 256

    def __post_init__(self) -> None:
        for f in ("max_bytes", "max_columns", "max_cells", "max_channel"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"TableLimits.{f} must be an integer >= 1, got {v!r}")


#: The limits the readers apply unless given others.
DEFAULT_LIMITS = TableLimits()


def _over(what: str, value: int, limit: int, field: str, path: str) -> LogFormatError:
    return LogFormatError(
        f"has {value} {what}, more than the limit of {limit}; pass "
        f"limits=TableLimits({field}=...) to the reader to allow more",
        path,
    )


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


def _parse_header(
    entries: Sequence[str], path: str, limits: TableLimits = DEFAULT_LIMITS
) -> tuple[list[str], list[str]]:
    if len(entries) > limits.max_columns:
        raise _over("columns", len(entries), limits.max_columns, "max_columns", path)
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


def _check_cells(data: np.ndarray, names: Sequence[str], path: str, finite: bool) -> None:
    bad = ~np.isfinite(data) if finite else np.zeros(data.shape, bool)
    if np.any(bad):
        r, c = np.argwhere(bad)[0]
        raise LogFormatError(
            f"value {data[r, c]} is not a finite number; repair or remove the sample",
            path,
            column=names[c],
            row=int(r) + 1,
        )


def _locate_bad_cell(lines: list[str], first: int, names: Sequence[str], path: str, why: str):
    """Raise the error naming the first cell (row, column, line) the reader refuses."""
    row = 0
    for k, line in enumerate(lines[first:]):
        text = line.rstrip("\r\n")
        if not text or text.lstrip().startswith("#"):
            continue
        row += 1
        lineno = first + k + 1
        if not text.strip():
            raise LogFormatError(
                f"line {lineno} holds only blanks; remove it", path, column=names[0], row=row
            )
        cells = text.split(",")
        if len(cells) != len(names):
            raise LogFormatError(
                f"has {len(cells)} fields, the header has {len(names)} (line {lineno})",
                path,
                row=row,
            )
        for c, cell in enumerate(cells):
            if not _NUMBER.match(cell):
                raise LogFormatError(
                    f"{cell.strip()!r} is not a number (line {lineno}); write ASCII decimal "
                    "numbers such as 1000 or 1.5e-3",
                    path,
                    column=names[c],
                    row=row,
                )
    raise LogFormatError(f"cannot be parsed as numbers: {why}", path)


def read_table(
    path: str | os.PathLike, limits: TableLimits | None = None, *, finite: bool = True
) -> Table:
    """Read a CSV or NPZ table with ``name [unit]`` headers; values as written.

    Args:
        path: The file.
        limits: What the file may ask for (:class:`TableLimits`); default
            :data:`DEFAULT_LIMITS`.
        finite: Refuse NaN and inf cells (``False``: keep them, e.g. for the forces
            file of ``handmodel estimate``, whose flagged samples may hold them).

    Raises:
        LogFormatError: Missing file, bad header, non-numeric or non-finite cell, ragged
            row (naming column and row), a file over the limits.
    """
    p = Path(path)
    limits = DEFAULT_LIMITS if limits is None else limits
    if not isinstance(limits, TableLimits):
        raise ParameterError(f"limits must be a TableLimits, got {type(limits).__name__}")
    if not p.is_file():
        raise LogFormatError("no such file", str(p))
    if p.suffix.lower() == ".npz":
        return _read_npz(p, limits, finite)
    return _read_csv(p, limits, finite)


def _read_csv(p: Path, limits: TableLimits, finite: bool) -> Table:
    where = str(p)
    try:
        size = p.stat().st_size
        if size > limits.max_bytes:
            raise _over("bytes", size, limits.max_bytes, "max_bytes", where)
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise LogFormatError(f"cannot read: {e}", where) from e
    lines = text.splitlines(keepends=True)
    meta, k = _leading_comments(lines)
    if k == len(lines):
        raise LogFormatError("no header row (expected e.g. 'time [s],current [A],...')", where)
    names, units = _parse_header(lines[k].rstrip("\r\n").split(","), where, limits)
    cells = (len(lines) - k - 1) * len(names)
    if cells > limits.max_cells:
        raise _over("cells (rows x columns)", cells, limits.max_cells, "max_cells", where)
    body_text = "".join(lines[k + 1 :])
    if not body_text.strip():
        raise LogFormatError("has a header but no data rows", where)
    try:
        data = np.loadtxt(
            io.StringIO(body_text), delimiter=",", comments="#", ndmin=2, dtype=float
        )
    except ValueError as e:
        _locate_bad_cell(lines, k + 1, names, where, str(e))
    if data.shape[1] != len(names):
        _locate_bad_cell(lines, k + 1, names, where, f"{data.shape[1]} columns")
    _check_cells(data, names, where, finite)
    return Table(where, tuple(names), tuple(units), data, meta)


def _leading_comments(lines: list[str]) -> tuple[dict[str, str], int]:
    """The ``# key: value`` metadata of the blank and comment lines that open a file,
    and the index of the first other line."""
    meta: dict[str, str] = {}
    k = 0
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        body = lines[k].lstrip().lstrip("#").strip()
        if ":" in body:
            key, value = body.split(":", 1)
            meta[key.strip()] = value.strip()
        k += 1
    return meta, k


def _read_npz(p: Path, limits: TableLimits, finite: bool) -> Table:
    where = str(p)
    header, data, meta_lines = npz_arrays(p, limits.max_bytes)
    names, units = _parse_header(header, where, limits)
    if data.ndim != 2 or data.shape[1] != len(names) or len(data) == 0:
        raise LogFormatError(
            f"'data' must have shape (N >= 1, {len(names)}), got {data.shape}", where
        )
    _check_cells(data, names, where, finite)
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
