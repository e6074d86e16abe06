"""TOML in and out for model and parameters files: a strict reader, ``tomli-w`` writer.

Reading uses :mod:`tomllib` (Python >= 3.11) or the ``tomli`` package (3.10); writing
uses ``tomli-w``, after turning NumPy scalars and arrays and tuples into plain numbers and
lists. Files are written atomically (:func:`handmodel._io.atomic_write_text`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text
from ..exceptions import ModelFileError, OptionalDependencyError

__all__ = ["read_toml", "toml_dumps", "toml_loads", "write_text_atomic", "write_toml"]


def toml_loads(text: str, where: str) -> dict:
    """The document in TOML ``text``; ``where`` names it in messages.

    Raises:
        ModelFileError: The text is not valid TOML.
        OptionalDependencyError: Python 3.10 without ``tomli``.
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        try:
            import tomli as tomllib
        except ImportError as e:
            raise OptionalDependencyError(
                "tomli", "sensing", "reading model files on Python 3.10"
            ) from e
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ModelFileError(f"{where}: not valid TOML: {e}") from e
    except RecursionError as e:
        raise ModelFileError(
            f"{where}: arrays or inline tables are nested too deeply to read; a model file "
            "needs at most lists of lists"
        ) from e


def read_toml(path: str | os.PathLike, what: str = "model file", where: str | None = None) -> dict:
    """The document in the TOML file ``path``; ``what`` and ``where`` (default: the
    path) name it in messages.

    Raises:
        ModelFileError: The file cannot be read or is not valid TOML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ModelFileError(f"cannot read {what} {p}: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        line = p.read_bytes()[: e.start].count(b"\n") + 1
        raise ModelFileError(
            f"{where or p}: not UTF-8 text (byte {e.object[e.start]:#04x} on line {line}); "
            "TOML files are UTF-8: re-save it as UTF-8"
        ) from e
    return toml_loads(text, str(p) if where is None else where)


def _plain(v: Any, where: str) -> Any:
    """``v`` with NumPy values and tuples made plain TOML values (lists, numbers)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x, f"{where}.{k}") for k, x in v.items()}
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x, where) for x in list(v)]
    raise ModelFileError(f"cannot write {where} = {v!r} to TOML (type {type(v).__name__})")


def toml_dumps(doc: Mapping[str, Mapping[str, Any]], header: str = "") -> str:
    """TOML text of a document ``{table: {key: value}}``, under a ``# header`` comment.

    Values are numbers, strings, booleans or (nested) lists of those; a value that is
    itself a mapping becomes a sub-table ``[table.key]``.

    Raises:
        ModelFileError: A value has no TOML form.
    """
    import tomli_w

    body = _plain(doc, "document")
    try:
        text = tomli_w.dumps(body)
    except (TypeError, ValueError) as e:
        raise ModelFileError(f"cannot write the document to TOML: {e}") from e
    lines = [f"# {h}" if h else "#" for h in header.splitlines()]
    return "\n".join([*lines, text]) if lines else text


def write_toml(
    path: str | os.PathLike,
    doc: Mapping[str, Mapping[str, Any]],
    header: str = "",
    *,
    what: str = "output",
) -> Path:
    """Write ``doc`` as TOML to ``path`` atomically; returns the path.

    Raises:
        ModelFileError: A value has no TOML form.
        OutputError: The file cannot be written.
    """
    return atomic_write_text(path, toml_dumps(doc, header), what=what)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`handmodel._io.atomic_write_text`)."""
    return atomic_write_text(path, text)
