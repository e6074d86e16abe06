"""Long logs in bounded memory: read a log chunk by chunk, write a table incrementally.

:class:`LogChunks` reads a sensor log (the CSV or NPZ format of
:mod:`handmodel.sensing.logs`) as a sequence of :class:`~handmodel.sensing.logs.Log`
chunks of at most ``chunk_size`` samples, with the same checks as
:func:`~handmodel.sensing.logs.read_log` (units, finite cells, strictly increasing time,
across chunk boundaries too); an error names the file, the column and the row counted
from the start of the file. Only one chunk is in memory at a time: an NPZ's ``data``
array is read from its ``.npy`` member row block by row block (the archive is never
decompressed whole), a CSV line block by line block.

:func:`write_table_chunks` writes a table whose rows come as a sequence of blocks, as
:func:`~handmodel.sensing.tables.write_table` would write their concatenation (same
header, metadata and number format), through :func:`handmodel._io.atomic_write`: the
rows go to a temporary file as they come, which is renamed over the destination only
once the last block is written, so a failure (or a kill) midway never leaves a partial
file.
"""

from __future__ import annotations

import io
import os
import zipfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from .._io import atomic_write
from ..exceptions import LogFormatError, ParameterError
from ._npz import _READ_ERRORS, _check_member, _member_header
from .logs import Log, log_from_table
from .tables import (
    DEFAULT_LIMITS,
    Table,
    TableLimits,
    _check_cells,
    _leading_comments,
    _locate_bad_cell,
    _over,
    _parse_header,
)

__all__ = ["LogChunks", "write_table_chunks"]


def _check_size(chunk_size) -> int:
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)):
        raise ParameterError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if chunk_size < 1:
        raise ParameterError(f"chunk_size must be >= 1 samples, got {chunk_size}")
    return int(chunk_size)


def shifted(e: LogFormatError, offset: int) -> LogFormatError:
    """``e`` with its row counted from the start of the file (``offset`` rows before)."""
    if e.row is None or offset == 0:
        return e
    where = [x for x in (e.path, f"column {e.column!r}" if e.column else None) if x]
    where.append(f"row {e.row}")
    message = str(e).removeprefix(", ".join(where) + ": ")
    return LogFormatError(message, e.path, e.column, e.row + offset)


class LogChunks:
    """A sensor log read ``chunk_size`` samples at a time.

    Args:
        path: The log (CSV, or NPZ by its ``.npz`` suffix).
        chunk_size: Samples per chunk (>= 1).
        limits: What the file may ask for (:class:`~handmodel.sensing.tables.TableLimits`).

    Attributes:
        path: The file, as a string.
        names, units: The columns, as written.
        meta: The ``# key: value`` lines (CSV) or ``meta`` strings (NPZ).

    Raises:
        LogFormatError: Missing file, bad header, a file over the limits.
        ParameterError: ``chunk_size`` is not an integer >= 1.

    Iterating yields :class:`~handmodel.sensing.logs.Log` chunks in file order; each
    iteration reads the file again from the start.
    """

    def __init__(
        self, path: str | os.PathLike, chunk_size: int, limits: TableLimits | None = None
    ) -> None:
        self.chunk_size = _check_size(chunk_size)
        self.limits = DEFAULT_LIMITS if limits is None else limits
        if not isinstance(self.limits, TableLimits):
            raise ParameterError(f"limits must be a TableLimits, got {type(limits).__name__}")
        p = Path(path)
        self.path = str(p)
        if not p.is_file():
            raise LogFormatError("no such file", self.path)
        self._npz = p.suffix.lower() == ".npz"
        self._rows: int | None = None
        if self._npz:
            self._open_npz()
        else:
            self._open_csv()
        if "time" not in self.names:
            raise LogFormatError("missing column 'time [s]'", self.path, column="time")

    # ------------------------------------------------------------------ CSV
    def _open_csv(self) -> None:
        p = Path(self.path)
        size = p.stat().st_size
        if size > self.limits.max_bytes:
            raise _over("bytes", size, self.limits.max_bytes, "max_bytes", self.path)
        head: list[str] = []
        with self._text() as fh:
            for line in fh:
                head.append(line)
                if line.strip() and not line.lstrip().startswith("#"):
                    break
        meta, k = _leading_comments(head)
        if k == len(head):
            raise LogFormatError(
                "no header row (expected e.g. 'time [s],current [A],...')", self.path
            )
        self._skip = len(head)
        names, units = _parse_header(head[k].rstrip("\r\n").split(","), self.path, self.limits)
        self.names, self.units, self.meta = tuple(names), tuple(units), meta

    def _text(self):
        try:
            return open(self.path, encoding="utf-8-sig", newline="")
        except OSError as e:
            raise LogFormatError(f"cannot read: {e}", self.path) from e

    def _csv_blocks(self) -> Iterator[np.ndarray]:
        names, size = self.names, self.chunk_size
        row, seen = 0, self._skip  # data rows and lines before the current block
        try:
            with self._text() as fh:
                for _ in range(self._skip):
                    next(fh)
                lines: list[str] = []
                count = 0
                for line in fh:
                    lines.append(line)
                    if line.strip("\r\n") and not line.lstrip().startswith("#"):
                        count += 1  # a data row (a line of blanks is refused by the parser)
                    if count == size:
                        yield self._parse(lines, row, seen)
                        row, seen = row + count, seen + len(lines)
                        lines, count = [], 0
                if count:
                    yield self._parse(lines, row, seen)
                    row += count
        except UnicodeDecodeError as e:
            raise LogFormatError(f"cannot read: {e}", self.path) from e
        if row == 0:
            raise LogFormatError("has a header but no data rows", self.path)
        if row * len(names) > self.limits.max_cells:  # pragma: no cover - size bound first
            raise _over("cells", row * len(names), self.limits.max_cells, "max_cells", self.path)

    def _parse(self, lines: list[str], offset: int, seen: int) -> np.ndarray:
        """The block's numbers; a bad cell is named by its row and line in the file
        (``offset`` data rows and ``seen`` lines precede the block)."""
        try:
            data = np.loadtxt(
                io.StringIO("".join(lines)), delimiter=",", comments="#", ndmin=2, dtype=float
            )
            if data.shape[1] == len(self.names):
                return data
            why = f"{data.shape[1]} columns"
        except ValueError as e:
            why = str(e)
        try:  # empty lines in front: the message's line numbers count from the file's top
            _locate_bad_cell([""] * seen + lines, seen, self.names, self.path, why)
        except LogFormatError as e:
            raise shifted(e, offset) from None
        raise AssertionError("unreachable")  # pragma: no cover

    # ------------------------------------------------------------------ NPZ
    def _open_npz(self) -> None:
        if not zipfile.is_zipfile(self.path):
            raise LogFormatError(
                "is not an NPZ archive (a ZIP of .npy arrays, as np.savez writes)", self.path
            )
        try:
            with zipfile.ZipFile(self.path) as zf:
                infos = {i.filename.removesuffix(".npy"): i for i in zf.infolist()}
                total = sum(i.file_size for i in infos.values())
                if total > self.limits.max_bytes:
                    raise _over("bytes", total, self.limits.max_bytes, "max_bytes", self.path)
                if "columns" not in infos or "data" not in infos:
                    raise LogFormatError(
                        "an NPZ log needs arrays 'columns' (header strings) and 'data' (N, C)",
                        self.path,
                    )
                small = {}
                for key in ("columns", "meta"):
                    if key in infos:
                        shape, dtype = _member_header(zf, infos[key].filename, self.path)
                        _check_member(key, shape, dtype, self.path)
                        with zf.open(infos[key].filename) as fh:
                            small[key] = np.lib.format.read_array(fh, allow_pickle=False)
                shape, dtype = _member_header(zf, infos["data"].filename, self.path)
                _check_member("data", shape, dtype, self.path)
        except LogFormatError:
            raise
        except _READ_ERRORS as e:
            raise LogFormatError(f"cannot read NPZ (truncated or corrupt?): {e}", self.path) from e
        names, units = _parse_header([str(s) for s in small["columns"]], self.path, self.limits)
        if shape[1] != len(names) or shape[0] == 0:
            raise LogFormatError(
                f"'data' must have shape (N >= 1, {len(names)}), got {tuple(shape)}", self.path
            )
        if shape[0] * shape[1] > self.limits.max_cells:
            cells = shape[0] * shape[1]
            raise _over("cells", cells, self.limits.max_cells, "max_cells", self.path)
        lines = [str(s) for s in small.get("meta", [])]
        meta = dict(s.split(":", 1) for s in lines if ":" in s)
        self.names, self.units = tuple(names), tuple(units)
        self.meta = {k.strip(): v.strip() for k, v in meta.items()}
        self._member, self._dtype, self._rows = infos["data"].filename, dtype, int(shape[0])

    def _npz_blocks(self) -> Iterator[np.ndarray]:
        C = len(self.names)
        width = C * self._dtype.itemsize
        try:
            with zipfile.ZipFile(self.path) as zf, zf.open(self._member) as fh:
                version = np.lib.format.read_magic(fh)
                read = (
                    np.lib.format.read_array_header_1_0
                    if version == (1, 0)
                    else np.lib.format.read_array_header_2_0
                )
                _, fortran, _ = read(fh)
                if fortran:
                    raise LogFormatError(
                        "'data' is stored in Fortran order, which cannot be read by rows; "
                        "write it with np.savez (C order) or read the log whole",
                        self.path,
                    )
                left = self._rows
                while left:
                    rows = min(left, self.chunk_size)
                    buf = fh.read(rows * width)
                    if len(buf) != rows * width:
                        raise LogFormatError("'data' is truncated", self.path)
                    yield np.frombuffer(buf, self._dtype).reshape(rows, C).astype(float)
                    left -= rows
        except LogFormatError:
            raise
        except _READ_ERRORS as e:
            raise LogFormatError(f"cannot read NPZ (truncated or corrupt?): {e}", self.path) from e

    # ------------------------------------------------------------------ chunks
    @property
    def n_samples(self) -> int:
        """Number of samples (counted once, by a pass over a CSV's lines)."""
        if self._rows is None:
            self._rows = sum(len(block) for block in self._csv_blocks())
        return self._rows

    def __iter__(self) -> Iterator[Log]:
        blocks = self._npz_blocks() if self._npz else self._csv_blocks()
        row, last = 0, None
        for data in blocks:
            try:
                _check_cells(data, self.names, self.path, True)
                table = Table(self.path, self.names, self.units, data, self.meta)
                log = log_from_table(table, self.limits)
            except LogFormatError as e:
                raise shifted(e, row) from None
            if last is not None and not log.time[0] > last:
                raise LogFormatError(
                    f"time does not increase strictly ({last:.9g} s then {log.time[0]:.9g} s)",
                    self.path,
                    column="time",
                    row=row + 1,
                )
            last = float(log.time[-1])
            row += len(data)
            yield log


def write_table_chunks(
    path: str | os.PathLike,
    header: Sequence[str],
    blocks: Iterable[np.ndarray],
    meta: Mapping[str, object] | None = None,
    *,
    rows: int | None = None,
    fmt: str = "%.10g",
) -> Path:
    """Write the blocks of rows (each (N_i, C)) as one table, atomically and
    incrementally (see the module docstring).

    Args:
        path: The destination: CSV, or NPZ for a ``.npz`` suffix.
        header: The ``"name [unit]"`` entries, C of them.
        blocks: The row blocks, in order (a generator: consumed as it is written).
        meta: Metadata, written as ``# key: value`` lines (CSV) or ``meta`` (NPZ).
        rows: The total number of rows: required for NPZ (its ``.npy`` header comes
            first); checked against the blocks.
        fmt: Number format of a CSV (as :func:`~handmodel.sensing.tables.write_table`).

    Raises:
        LogFormatError: A block of the wrong width, or not ``rows`` rows in all.
        ParameterError: An NPZ destination without ``rows``.
    """
    p = Path(path)
    C = len(header)
    meta_lines = [f"{k}: {v}" for k, v in (meta or {}).items()]
    npz = p.suffix.lower() == ".npz"
    if npz and rows is None:
        raise ParameterError("write_table_chunks needs rows= (the total) for an NPZ file")

    def checked(block) -> np.ndarray:
        arr = np.asarray(block, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != C:
            raise LogFormatError(
                f"a block has shape {arr.shape} but the header has {C} columns", str(p)
            )
        return arr

    def done(total: int) -> None:
        if rows is not None and total != rows:
            raise LogFormatError(f"{total} rows were written, {rows} announced", str(p))

    if npz:

        def write(fh):
            with zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
                for key, arr in (
                    ("columns", np.array(header)),
                    ("meta", np.array(meta_lines, dtype=str)),
                ):
                    with zf.open(f"{key}.npy", "w") as m:
                        np.lib.format.write_array(m, arr, allow_pickle=False)
                with zf.open("data.npy", "w", force_zip64=True) as m:
                    info = {"descr": "<f8", "fortran_order": False, "shape": (rows, C)}
                    np.lib.format.write_array_header_2_0(m, info)
                    total = 0
                    for block in blocks:
                        arr = np.ascontiguousarray(checked(block), dtype="<f8")
                        m.write(arr.tobytes())
                        total += len(arr)
                    done(total)

    else:

        def write(fh):
            txt = io.StringIO()
            for line in meta_lines:
                txt.write(f"# {line}\n")
            txt.write(",".join(header) + "\n")
            fh.write(txt.getvalue().encode("utf-8"))
            total = 0
            for block in blocks:
                arr = checked(block)
                txt = io.StringIO()
                np.savetxt(txt, arr, delimiter=",", fmt=fmt)
                fh.write(txt.getvalue().encode("utf-8"))
                total += len(arr)
            done(total)

    return atomic_write(p, write)
