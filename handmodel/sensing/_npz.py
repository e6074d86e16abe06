"""Private: the arrays of an NPZ table, checked from the archive's headers before reading.

An NPZ file is a ZIP archive of ``.npy`` members. Before any array is read, the ZIP
directory gives each member's decompressed size (the reader never inflates more than
that) and each member's ``.npy`` header gives its dtype and shape, so a small file that
would inflate to gigabytes, a complex, date or object array, or a 0-d ``columns`` is
refused with :class:`~handmodel.exceptions.LogFormatError` naming the file and the array.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..exceptions import LogFormatError

#: The arrays of an NPZ table: (what it holds, accepted dtype kinds, accepted ndim).
_ARRAYS = {
    "columns": ("the header strings", "US", (1,)),
    "data": ("an (N, C) array of real numbers", "biuf", (2,)),
    "meta": ("'key: value' strings", "US", (1,)),
}
_READ_ERRORS = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error)


def _member_header(zf: zipfile.ZipFile, name: str, where: str):
    """(shape, dtype) from the ``.npy`` header of member ``name``."""
    with zf.open(name) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        else:
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
    return shape, dtype


def _check_member(key: str, shape, dtype: np.dtype, where: str) -> None:
    what, kinds, ndims = _ARRAYS[key]
    if dtype.kind == "c":
        raise LogFormatError(
            f"array {key!r} is complex ({dtype}); a log holds real numbers (the imaginary "
            "part would be lost)",
            where,
        )
    if dtype.kind in "mM":
        raise LogFormatError(
            f"array {key!r} holds dates or durations ({dtype}); write SI numbers (time [s])",
            where,
        )
    if dtype.kind not in kinds:
        raise LogFormatError(f"array {key!r} must be {what}, got dtype {dtype}", where)
    if len(shape) not in ndims:
        raise LogFormatError(
            f"array {key!r} must be {what} ({ndims[0]}-D), got shape {tuple(shape)}", where
        )


def npz_arrays(p: Path, max_bytes: int) -> tuple[list[str], np.ndarray, list[str]]:
    """The header entries, the data and the metadata lines of an NPZ table.

    Args:
        p: The file.
        max_bytes: Largest total decompressed size of the archive's members [bytes].

    Raises:
        LogFormatError: Not an NPZ archive (e.g. a ``.npy`` file), truncated or
            corrupt, too large once decompressed, missing ``columns`` or ``data``, or an
            array of the wrong dtype or shape.
    """
    where = str(p)
    if not zipfile.is_zipfile(p):
        raise LogFormatError(
            "is not an NPZ archive (a ZIP of .npy arrays, as np.savez writes; a single "
            ".npy array has no column names): write it with handmodel.sensing.write_log "
            "or np.savez(path, columns=..., data=...)",
            where,
        )
    try:
        with zipfile.ZipFile(p) as zf:
            return _read_members(zf, where, max_bytes)
    except LogFormatError:
        raise
    except _READ_ERRORS as e:
        raise LogFormatError(f"cannot read NPZ (truncated or corrupt?): {e}", where) from e


def _read_members(zf: zipfile.ZipFile, where: str, max_bytes: int):
    infos = {i.filename.removesuffix(".npy"): i for i in zf.infolist()}
    total = sum(i.file_size for i in infos.values())
    if total > max_bytes:
        raise LogFormatError(
            f"decompresses to {total} bytes, more than the limit of {max_bytes}; pass "
            f"limits=TableLimits(max_bytes=...) to read it",
            where,
        )
    if "columns" not in infos or "data" not in infos:
        raise LogFormatError(
            "an NPZ log needs arrays 'columns' (header strings) and 'data' (N, C); it "
            f"has {', '.join(sorted(infos)) or 'none'}",
            where,
        )
    out = {}
    for key in _ARRAYS:
        if key not in infos:
            continue
        shape, dtype = _member_header(zf, infos[key].filename, where)
        _check_member(key, shape, dtype, where)
        claimed = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if claimed > infos[key].file_size:
            raise LogFormatError(
                f"array {key!r} claims shape {tuple(shape)} ({claimed} bytes) but holds "
                f"{infos[key].file_size} bytes: the file is truncated or corrupt",
                where,
            )
        with zf.open(infos[key].filename) as fh:
            out[key] = np.lib.format.read_array(fh, allow_pickle=False)
    header = [str(s) for s in out["columns"]]
    data = np.asarray(out["data"], dtype=float)
    meta = [str(s) for s in out.get("meta", [])]
    return header, data, meta
