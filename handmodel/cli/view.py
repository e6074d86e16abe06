"""Sub-command ``view``: a finger or hand and its forces in the browser, live or as a page."""

from __future__ import annotations

import re
import sys
import time

import numpy as np

from ..exceptions import InputError, LogFormatError, ModelFileError
from . import _shared
from ._target import load_target

#: At most this many animation frames; longer logs are decimated evenly.
MAX_FRAMES = 2000
#: Relative angles beyond this [rad] in a forces file are not drawn (their sums overflow).
_MAX_ANGLE = 1e6


def register(sub) -> None:
    """Add ``view`` to ``sub``."""
    p = sub.add_parser(
        "view",
        help="show the finger and its contact forces in the browser (live or as one HTML page)",
        description="Draw the finger from its URDF visuals with an arrow per phalanx for its "
        "contact force. With --log, replay the log as an animation: a forces file from "
        "'handmodel estimate' (theta{j} and lambda{j} columns) is shown as is; a sensor log "
        "is run through the sensing chain and the model's estimator first. The live server "
        "listens on 127.0.0.1 unless --host says otherwise. A forces file must belong to the "
        "model (its lambda columns and recorded phalanges match the model's), else it is "
        "refused, naming the mismatch.",
    )
    p.add_argument("--model", required=True, help="model file (TOML) or URDF, finger or hand")
    p.add_argument(
        "--params", help="parameters file from 'handmodel calibrate' (a sensor log's estimate)"
    )
    p.add_argument("--log", help="forces file from 'handmodel estimate', or a sensor log")
    p.add_argument("--out", metavar="HTML", help="write a self-contained page here")
    p.add_argument("--host", default="127.0.0.1", help="interface to serve on (127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="HTTP port (first free from 7000)")
    p.add_argument(
        "--no-serve", action="store_true", help="do not start a live server (needs --out)"
    )
    p.add_argument(
        "--hold",
        type=float,
        default=None,
        metavar="SECONDS",
        help="keep the live server up this long, then exit (default: until Ctrl-C)",
    )
    p.add_argument(
        "--scale", type=float, default=None, help="arrow length per newton [m/N] (0.05)"
    )
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="folder for package:// paths (meshes); repeatable",
    )
    _shared.add_hypothesis_arguments(p)
    p.set_defaults(func=_view)


def trajectory(target, log_path: str, args=None):
    """Time [s], coordinates (T, n) [rad], forces (T, m) [N] from a forces file or log
    (every finger's, concatenated in finger order). For a hand whose fingers share a
    coordinate: the hand's coordinates, and a fourth value, the force ranges (T, m, 2)
    [N] of the forces the torques do not determine (or ``None``), see
    :func:`handmodel.cli._shared.trajectory` (``args``: its ``--grasp``/``--pads``).

    Raises:
        LogFormatError: A forces file of another model (its phalanges or columns do not
            match), or a file with neither the forces-file columns nor a sensor log's.
        ModelFileError: A sensor log needs a model file with elastic parameters.
    """
    from ..sensing.logs import read_table

    table = read_table(log_path, finite=False)  # a forces file flags rows with nan/inf
    if target.hand is not None and target.hand.shared:
        return _shared.trajectory(args, target, table)
    if any(_LAMBDA.fullmatch(c) for c in table.names):
        return _forces_file(target, table, log_path)
    if target.model is None:
        raise ModelFileError(
            f"{log_path} is a sensor log (no lambda{{j}} columns): estimating its forces "
            "needs a model file (TOML) with [transmission] and [elastic], not a URDF; or "
            "pass the forces file 'handmodel estimate' writes"
        )
    from ..sensing.logs import read_log
    from ._target import estimate, measure, require_sensing

    log = read_log(log_path)
    if log.theta is None:
        require_sensing("view", "vqf")
    motor = None if log.force is not None else target.model.motor()
    meas = measure(target, log, "vqf", target.model.gravity, motor)
    est = estimate(target, target.estimators(), meas.q, meas.f, meas.g)
    return meas.time, meas.q, est.forces


_LAMBDA = re.compile(r"lambda(\d+)")


def check_forces_file(target, table, log_path: str) -> None:
    """The forces file belongs to the model: one ``lambda{j}`` column per phalanx of the
    model and, where the file records them (``# phalanges:``, written by ``handmodel
    estimate``), the same phalanx links in the same order.

    Raises:
        LogFormatError: The mismatch, named (the column, the file's and the model's
            phalanx), and the fix.
    """
    m = target.m
    have = sorted(int(g.group(1)) for c in table.names if (g := _LAMBDA.fullmatch(c)))
    fix = (
        "view it with the model it was estimated with, or re-run 'handmodel estimate "
        f"--model {target.path}'"
    )
    if have != list(range(1, m + 1)):
        extra = sorted(set(have) - set(range(1, m + 1)))
        missing = sorted(set(range(1, m + 1)) - set(have))
        col = f"lambda{extra[0] if extra else missing[0]}"
        raise LogFormatError(
            f"the forces file has {len(have)} lambda column(s) but {target.path} has {m} "
            f"phalanges ({target.describe_fingers()}); {fix}",
            log_path,
            col,
        )
    recorded = table.meta.get("phalanges")
    if recorded is None:
        return
    theirs = tuple(recorded.split())
    ours = target.phalanges
    if theirs != ours:
        j = next(
            (i for i, (a, b) in enumerate(zip(theirs, ours)) if a != b),
            min(len(theirs), len(ours)),
        )
        a = theirs[j] if j < len(theirs) else "(none)"
        b = ours[j] if j < len(ours) else "(none)"
        raise LogFormatError(
            f"lambda{j + 1} is phalanx {a!r} in the forces file but {b!r} in {target.path}: "
            f"the forces belong to another model; {fix}",
            log_path,
            f"lambda{j + 1}",
        )


def _forces_file(target, table, log_path: str):
    """Time [s], coordinates [rad], forces [N] of a forces file (its columns in SI)."""
    from ..sensing.logs import UNITS

    check_forces_file(target, table, log_path)
    m = target.m
    theta_cols = [f"theta{j + 1}" for j in range(m)]
    for c in [*theta_cols, "time"]:
        if c not in table.names:
            raise LogFormatError(
                f"a forces file needs {c!r} beside the lambda columns", log_path, c
            )

    def si(name, kind):
        unit = table.units[table.names.index(name)]
        if unit not in UNITS[kind]:
            raise LogFormatError(
                f"unit [{unit}] not accepted; use one of {', '.join(UNITS[kind])}",
                log_path,
                name,
            )
        return table.column(name) * UNITS[kind][unit]

    theta = np.column_stack([si(c, "angle") for c in theta_cols])
    forces = np.column_stack([table.column(f"lambda{j + 1}") for j in range(m)])
    # rows 'estimate' flagged invalid are drawn without forces (theirs may be nan, huge)
    shown = np.isfinite(forces).all(axis=1)
    if "valid" in table.names:
        shown &= table.column("valid") == 1
    # a posture no kinematics can draw (nan, or angles like 1e308 rad whose sum
    # overflows) is drawn open, without forces
    drawable = np.all(np.isfinite(theta) & (np.abs(theta) <= _MAX_ANGLE), axis=1)
    forces = np.where((shown & drawable)[:, None], forces, 0.0)
    time, theta = si("time", "time"), np.where(drawable[:, None], theta, 0.0)
    bad = ~np.isfinite(time)
    if bad.any():
        raise LogFormatError("time is not finite", log_path, "time", row=int(np.argmax(bad)) + 1)
    return time, target.from_relative_angles(theta), forces


def _view(args) -> int:
    from ..viz.viewer import ForceViewer

    if args.hold is not None and not (np.isfinite(args.hold) and args.hold >= 0):
        raise InputError(
            f"--hold must be a finite number of seconds >= 0, got {args.hold}; leave it out "
            "to keep the server up until Ctrl-C",
            "--hold",
        )
    if args.no_serve and not args.out:
        raise InputError("--no-serve writes nothing without --out PAGE.html", "--out")
    if args.out:
        from .._io import check_writable

        check_writable(args.out, what="--out")
    target = load_target(args.model, args.package_dir, args.params)
    _shared.refuse_unshared(args, target)
    traj = None if args.log is None else trajectory(target, args.log, args)
    style = _style(args.scale, None if traj is None else traj[2])
    viewer = ForceViewer(target.drawn, args.host, args.port, serve=not args.no_serve, style=style)
    try:
        if traj is None:
            lo, hi = target.lower, target.upper
            q = np.where(np.isfinite(lo + hi), 0.5 * (lo + hi), 0.0)
            if target.hand is not None and target.hand.shared:
                q = _shared.hand_q0(target.hand)
            viewer.show(q, np.zeros(target.m))
        else:
            _replay(viewer, *traj)
        if args.out:
            print(f"wrote {viewer.save_html(args.out)}")
        if viewer.url:
            print(f"live view: {viewer.url}", flush=True)
            _hold(args.hold)
    finally:
        viewer.close()
    return 0


def _style(scale: float | None, forces: np.ndarray | None):
    """The arrow style: ``--scale`` [m/N], colours up to the largest force [N] replayed."""
    from ..viz.arrows import ArrowStyle

    style = ArrowStyle() if scale is None else ArrowStyle(scale=scale)
    peak = float(np.max(forces)) if forces is not None and forces.size else 0.0
    return ArrowStyle(scale=style.scale, max_force=peak) if peak > 0 else style


def _replay(viewer, t: np.ndarray, q: np.ndarray, forces: np.ndarray, span=None) -> None:
    """Animate a trajectory (with force ranges ``span`` (T, m, 2) [N], or ``None``),
    decimated to at most :data:`MAX_FRAMES` frames."""
    step = max(1, int(np.ceil(len(t) / MAX_FRAMES)))
    t, q, forces = t[::step], q[::step], forces[::step]
    dt = float(np.mean(np.diff(t))) if len(t) > 1 else 1.0
    viewer.animate(q, forces, dt, force_range=None if span is None else span[::step])
    decimated = f" ({step}x decimated)" if step > 1 else ""
    print(f"{len(t)} frames, {dt:.4g} s apart{decimated}")


def _hold(seconds: float | None) -> None:
    """Keep the server up for ``seconds`` (``None``: until Ctrl-C)."""
    try:
        if seconds is None:
            print("press Ctrl-C to stop", file=sys.stderr, flush=True)
            while True:
                time.sleep(3600)
        time.sleep(max(0.0, seconds))
    except KeyboardInterrupt:
        pass
