"""Shared by the reproductions: phalanx names and the JSON + figure writer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: Names of the three phalanges of the paper's finger, base to tip.
PHALANX_NAMES = ("proximal", "medial", "distal")


def write_outputs(out, name: str, data: dict, plot) -> list[Path]:
    """Write ``<name>.json`` and, through ``plot(path)``, ``<name>.png`` under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    js = out / f"{name}.json"
    write_json(js, data)
    return [plot(out / f"{name}.png"), js]


def write_json(path: Path, data: dict) -> None:
    def default(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        raise TypeError(type(o).__name__)

    path.write_text(json.dumps(data, indent=2, default=default, allow_nan=True) + "\n")
