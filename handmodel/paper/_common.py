"""Shared by the reproductions: phalanx names and the output writers.

Every reproduction writes its numbers with :func:`write_json` (and text with
:func:`write_text`), atomically through :mod:`handmodel._io`, and its figures with
:func:`handmodel._optional.save_figure`; :func:`write_outputs` does both for the
one-figure reproductions.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._io import atomic_write_text

#: Names of the three phalanges of the paper's finger, base to tip.
PHALANX_NAMES = ("proximal", "medial", "distal")


def write_outputs(out, name: str, data: dict, plot: Callable[[Path], Path]) -> list[Path]:
    """Write ``<name>.json`` and, through ``plot(path)``, ``<name>.png`` under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    js = out / f"{name}.json"
    write_json(js, data)
    return [plot(out / f"{name}.png"), js]


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON (NumPy arrays and scalars as lists and numbers)."""

    def default(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        raise TypeError(type(o).__name__)

    text = json.dumps(data, indent=2, default=default, allow_nan=True) + "\n"
    return atomic_write_text(path, text, what="reproduction output")


def write_text(path: str | Path, text: str) -> Path:
    """Write a text file (a table, a report) atomically."""
    return atomic_write_text(path, text, what="reproduction output")
