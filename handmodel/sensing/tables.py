"""Tables of samples with ``name [unit]`` headers, as CSV or NPZ: strict readers, atomic
writers. The sensor-log format (:mod:`handmodel.sensing.logs`) is such a table.

**CSV.** Optional comment lines starting with ``#`` (``# key: value`` lines are kept as
metadata), then one header row, then one row per sample, comma separated. Every header
entry is ``name [unit]``. Every cell must be a finite number.

**NPZ.** Two arrays: ``columns``, the header entries as strings (``"time [s]"``, ...),
and ``data``, an (N, C) float array; optionally ``meta``, an array of ``"key: value"``
strings. Same checks.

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

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*\[\s*([^\[\]]*?)\s*\]\s*$")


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
    if not p.is_file():
        raise LogFormatError("no such file", str(p))
    if p.suffix.lower() == ".npz":
        return _read_npz(p)
    return _read_csv(p)


def _read_csv(p: Path) -> Table:
    where = str(p)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise LogFormatError(f"cannot read: {e}", where) from e
    lines = text.splitlines(keepends=True)
    meta, k = _leading_comments(lines)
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


def _read_npz(p: Path) -> Table:
    where = str(p)
    header, data, meta_lines = _npz_arrays(p)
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


def _npz_arrays(p: Path) -> tuple[list[str], np.ndarray, list[str]]:
    """The header entries, the data and the metadata lines of an NPZ table."""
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
    return header, data, meta_lines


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
