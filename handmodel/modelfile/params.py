"""Parameters files: an ``[elastic]`` table and its ``[calibration]``, in TOML.

What ``handmodel calibrate`` writes and ``--params`` reads (SI: ``k`` [N/m], ``R`` [m],
``beta`` [rad]): :func:`load_params` reads and validates one, :func:`save_params` writes
one atomically. :meth:`~handmodel.modelfile.schema.ModelFile.with_elastic` puts its
``[elastic]`` table into a model file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..exceptions import ModelFileError
from ._checks import table
from .elastic import elastic_params, elastic_table
from .toml import read_toml, write_toml

__all__ = ["load_params", "save_params"]

_PARAMS_HEADER = "handmodel elastic parameters (SI: k [N/m], R [m], beta [rad])"


def load_params(path: str | os.PathLike) -> dict[str, Any]:
    """Read a parameters file: ``{"elastic": {...}, "calibration": {...}}``.

    Raises:
        ModelFileError: Missing file or no valid ``[elastic]`` table.
    """
    p = Path(path)
    doc = read_toml(p, "parameters file")
    if "elastic" not in doc:
        raise ModelFileError(f"{p}: a parameters file needs an [elastic] table")
    known = {"elastic", "calibration"}
    if set(doc) - known:
        raise ModelFileError(
            f"{p}: unknown table(s) {', '.join(sorted(set(doc) - known))} in a parameters "
            "file; tables: calibration, elastic"
        )
    return {
        "elastic": elastic_params(doc["elastic"], str(p)),
        "calibration": table(doc, "calibration", str(p)),
    }


def save_params(
    path: str | os.PathLike, elastic, calibration: Mapping[str, Any] | None = None
) -> Path:
    """Write a parameters file (``[elastic]`` and ``[calibration]``) atomically.

    ``elastic`` is a field or an ``[elastic]`` table (a hand's, over its coordinates).

    Raises:
        OutputError: The file cannot be written.
    """
    table = dict(elastic) if isinstance(elastic, Mapping) else elastic_table(elastic)
    doc: dict[str, dict[str, Any]] = {"elastic": table}
    if calibration:
        doc["calibration"] = dict(calibration)
    return write_toml(path, doc, _PARAMS_HEADER, what="parameters file")
