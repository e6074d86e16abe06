"""The ``reproduce`` sub-command: ``handmodel reproduce NAME --out DIR``.

Each reproduction is a function ``func(out, *, quick, progress) -> list[Path]`` that
writes its figures and numbers under ``out`` and returns the paths. They are listed in
:data:`REPRODUCTIONS` as ``"module:function"`` strings, imported only when run (so an
optional dependency of one does not burden the others). Adding one is one line in that
dict, or a call to :func:`register_reproduction` from code imported before the command
line is built.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from ..exceptions import UnknownNameError

#: name -> (target ``"module:function"``, one-line description).
REPRODUCTIONS: dict[str, tuple[str, str]] = {
    "fig3": (
        "handmodel.paper.fig3:reproduce_fig3",
        "Fig. 3: the naive pseudo-inverse puts forces off the finger",
    ),
    "fig4": (
        "handmodel.paper.fig4:reproduce_fig4",
        "Fig. 4: sensitivity of the estimate to inclined forces and moments",
    ),
    "fig4_readings": (
        "handmodel.paper.fig4_readings:reproduce_fig4_readings",
        "Fig. 4: which readings of Sec. V reproduce the paper's worst case (a table)",
    ),
    "grasps": (
        "handmodel.paper.grasps:reproduce",
        "Fig. 10-11: cylinder grasps in MuJoCo, estimated vs true force per phalanx",
    ),
    "compare": ("handmodel.paper.compare:reproduce_compare", "every estimator on the same cases"),
}


def register_reproduction(name: str, target: str, description: str = "") -> None:
    """Add (or replace) a reproduction: ``target`` is ``"module:function"``."""
    REPRODUCTIONS[name] = (target, description)


def resolve(name: str):
    """The function of a reproduction.

    Raises:
        UnknownNameError: No reproduction of that name.
    """
    if name not in REPRODUCTIONS:
        raise UnknownNameError("reproduction", name, sorted(REPRODUCTIONS))
    module, _, func = REPRODUCTIONS[name][0].partition(":")
    return getattr(importlib.import_module(module), func)


def register(sub) -> None:
    """Add ``reproduce`` to the sub-command parsers ``sub``."""
    listing = "; ".join(f"{k}: {v[1]}" for k, v in sorted(REPRODUCTIONS.items()))
    p = sub.add_parser(
        "reproduce",
        help="reproduce a figure of the paper (PNG + JSON)",
        description="Reproduce a figure of the paper. " + listing,
    )
    p.add_argument("name", metavar="NAME", help="one of: " + ", ".join(sorted(REPRODUCTIONS)))
    p.add_argument("--out", required=True, type=Path, help="folder for the PNG and JSON files")
    p.add_argument("--quick", action="store_true", help="a small grid, for a smoke run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_reproduce)


def _reproduce(args) -> int:
    from .._io import check_writable

    func = resolve(args.name)
    check_writable(args.out / f"{args.name}.json", what="--out")
    paths = func(args.out, quick=args.quick, progress=False if args.no_progress else None)
    for path in paths:
        print(path)
    return 0
