"""TOML in and out for model files: a strict reader and a small writer of flat tables, atomic."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text
from ..exceptions import ModelFileError, OptionalDependencyError


# ---------------------------------------------------------------------- TOML in/out
def _toml_loads(text: str, where: str) -> dict:
    try:
        import tomllib
    except ImportError:  # Python 3.10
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


def _toml_value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(v, str):
        out = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{out}"'
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x, where) for x in list(v)) + "]"
    raise ModelFileError(f"cannot write {where} = {v!r} to TOML (type {type(v).__name__})")


def _toml_key(k: str) -> str:
    ok = k and all(c.isalnum() or c in "_-" for c in k)
    return k if ok else _toml_value(k, k)


def toml_dumps(doc: Mapping[str, Mapping[str, Any]], header: str = "") -> str:
    """TOML text of a two-level document ``{table: {key: value}}``.

    Values are numbers, strings, booleans or (nested) lists of those; a value that is
    itself a mapping becomes a sub-table ``[table.key]``.
    """
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    for table, body in doc.items():
        plain = {k: v for k, v in body.items() if not isinstance(v, Mapping)}
        subs = {k: v for k, v in body.items() if isinstance(v, Mapping)}
        if plain or not subs:
            lines += ["", f"[{_toml_key(table)}]"]
            lines += [f"{_toml_key(k)} = {_toml_value(v, k)}" for k, v in plain.items()]
        for k, sub in subs.items():
            lines += ["", f"[{_toml_key(table)}.{_toml_key(k)}]"]
            lines += [f"{_toml_key(a)} = {_toml_value(b, a)}" for a, b in sub.items()]
    return "\n".join(lines).lstrip("\n") + "\n"


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`handmodel._io.atomic_write_text`)."""
    return atomic_write_text(path, text)
