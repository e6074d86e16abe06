"""The ``plot`` sub-command: a forces file's contact forces over time, as a PNG.

One line per phalanx (``lambda{j}`` [N], labelled with the phalanx links the file records),
invalid samples (``valid`` = 0) shaded grey. Needs matplotlib (the ``plot`` extra),
checked before anything is read. With ``--model`` the file is first checked to belong to
that model (as ``handmodel view`` does).
"""

from __future__ import annotations

import io
import re

import numpy as np

from .._optional import require
from ..exceptions import LogFormatError

_LAMBDA = re.compile(r"lambda(\d+)")


def register(sub) -> None:
    """Add ``plot`` to ``sub``."""
    p = sub.add_parser(
        "plot",
        help="draw the contact forces of a forces file over time (PNG)",
        description="One line per phalanx from a forces file of 'handmodel estimate', "
        "invalid samples shaded. Needs matplotlib: pip install 'handmodel[plot]'.",
    )
    p.add_argument("forces", help="forces file from 'handmodel estimate' (CSV or NPZ)")
    p.add_argument("--out", required=True, metavar="PNG", help="image to write")
    p.add_argument("--model", help="check the file belongs to this model file first")
    p.add_argument("--title", default=None, help="figure title (default: the file name)")
    p.set_defaults(func=run)


def _invalid_spans(t: np.ndarray, valid: np.ndarray) -> list[tuple[float, float]]:
    """``(start, stop)`` times [s] of each run of invalid samples, each sample covering
    half the interval to its neighbours."""
    if len(t) == 1:
        return [] if valid[0] else [(t[0] - 0.5, t[0] + 0.5)]
    edges = np.concatenate([[t[0]], 0.5 * (t[1:] + t[:-1]), [t[-1]]])
    bad = np.flatnonzero(~valid)
    spans, start = [], None
    for k, i in enumerate(bad):
        start = i if start is None else start
        if k + 1 == len(bad) or bad[k + 1] != i + 1:
            spans.append((float(edges[start]), float(edges[i + 1])))
            start = None
    return spans


def figure_png(table, title: str) -> bytes:
    """The PNG bytes of the forces plot of a forces-file table.

    Raises:
        LogFormatError: No ``lambda{j}`` or ``time`` column.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..sensing.logs import UNITS

    cols = sorted(
        ((int(g.group(1)), c) for c in table.names if (g := _LAMBDA.fullmatch(c))),
    )
    if not cols:
        raise LogFormatError(
            "no lambda{j} columns: not a forces file of 'handmodel estimate'",
            table.path,
            "lambda1",
        )
    if "time" not in table.names:
        raise LogFormatError("a forces file needs a time column", table.path, "time")
    unit = table.units[table.names.index("time")]
    if unit not in UNITS["time"]:
        raise LogFormatError(
            f"unit [{unit}] not accepted; use one of {', '.join(UNITS['time'])}",
            table.path,
            "time",
        )
    t = table.column("time") * UNITS["time"][unit]
    valid = table.column("valid") > 0.5 if "valid" in table.names else np.ones(len(t), dtype=bool)
    names = table.meta.get("phalanges", "").split()
    if len(names) != len(cols):
        names = [c for _, c in cols]
    fig = Figure(figsize=(8, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for k, (t0, t1) in enumerate(_invalid_spans(t, valid)):
        ax.axvspan(t0, t1, color="0.85", lw=0, label="invalid sample" if k == 0 else None)
    for (j, c), name in zip(cols, names):
        ax.plot(t, table.column(c), lw=1.2, label=f"{j}: {name}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("normal force on the object [N]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", ncol=2 if len(cols) > 6 else 1, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def run(args) -> int:
    """Draw the forces file; returns the exit code."""
    from pathlib import Path

    from .._io import atomic_write_bytes
    from ..sensing.logs import read_table

    require("matplotlib", "plot", "handmodel plot")
    table = read_table(args.forces)
    if args.model:
        from ._target import load_target
        from .view import check_forces_file

        check_forces_file(load_target(args.model), table, args.forces)
    png = figure_png(table, args.title or Path(args.forces).name)
    print(f"wrote {atomic_write_bytes(args.out, png, what='plot')}")
    return 0
