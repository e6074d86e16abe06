"""The descriptions shipped with the package (the repository's ``urdf/`` folder).

In the wheel they are the package ``handmodel.data``; they are found with
:mod:`importlib.resources`, so they work from an installed wheel, an editable install
and a checkout alike.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .exceptions import UnknownNameError


def data_dir() -> Path:
    """The folder holding the bundled URDFs and model files."""
    return Path(str(resources.files("handmodel.data")))


def bundled(name: str) -> Path:
    """Path of one bundled file, e.g. ``bundled("softhand_finger.urdf")``.

    Raises:
        UnknownNameError: No such file is shipped; the message lists those that are.
    """
    folder = data_dir()
    path = folder / name
    if not path.is_file():
        shipped = sorted(p.name for p in folder.iterdir() if p.suffix in (".urdf", ".toml"))
        raise UnknownNameError("bundled file", name, shipped)
    return path
