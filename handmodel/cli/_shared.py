"""``estimate`` and ``view`` on a hand whose fingers share coordinates.

A hand with one motor across fingers (:attr:`Hand.shared
<handmodel.model.hand.Hand.shared>`: the Robotiq 2F-85/2F-140, ``finger_joint``) is
estimated as one balance over its coordinates by
:class:`~handmodel.estimation.shared.SharedHandEstimator`, not finger by finger. Its log
has one column per hand coordinate (:mod:`handmodel.sensing.coordinates`); its terms come
from the model file (:mod:`handmodel.modelfile.shared_terms`) or, for a plain URDF, from
``--r`` (moment arms [m]), ``--stiffness``/``--rest`` (a linear spring) and ``--alpha``.

Its forces file has, per sample: ``time``, ``force``, each coordinate (its name, [rad]),
then per phalanx ``j`` (fingers in order, as the hand's log numbers them)
``lambda{j}`` [N], the force where the system determines it and ``nan`` where it does
not (never one solution picked silently), ``lambda{j}_min``/``lambda{j}_max`` [N] the
least and greatest force over every non-negative solution, ``determined{j}``; then
``valid``, ``underdetermined``, ``consistent`` and the other flags. ``--grasp``,
``--pads`` and ``--load`` add a :class:`~handmodel.estimation.shared.GraspHypothesis`
that makes a gripper's grasp determined.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..exceptions import LogFormatError, ParameterError
from ._common import bar

#: Samples per estimation block: an underdetermined sample's ranges take two linear
#: programmes per phalanx (milliseconds), so the progress bar moves in small steps.
SHARED_BLOCK = 500
#: The default gravity of a URDF without a model file, base frame [m/s^2].
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)


class _Default(str):
    """An option's default value, told apart from the same value given explicitly."""


# ---------------------------------------------------------------------- options
def add_hypothesis_arguments(p):
    """``--grasp``, ``--pads``, ``--load``: the grasp hypothesis of a shared hand; the
    argument group they are in."""
    g = p.add_argument_group(
        "hands whose fingers share a coordinate (one motor across fingers)",
        "the hand is solved as one balance (SharedHandEstimator); without a hypothesis a "
        "one-motor gripper is underdetermined and its force ranges are written",
    )
    g.add_argument(
        "--grasp",
        action="store_true",
        help="add the grasp hypothesis: one contact per finger on its distal phalanx, the "
        "object in balance under the contact forces (and --load)",
    )
    g.add_argument(
        "--pads",
        nargs="+",
        metavar="FINGER[=LINK]",
        help="the fingers (and phalanx links) that touch the object; implies --grasp",
    )
    g.add_argument(
        "--load",
        nargs=3,
        type=float,
        metavar=("FX", "FY", "FZ"),
        help="external force on the object other than the contacts, base frame [N] (its "
        "weight); implies --grasp; default 0",
    )
    return g


def add_arguments(p) -> None:
    """The shared-hand options of ``estimate`` (call after ``--method`` is added)."""
    g = add_hypothesis_arguments(p)
    g.add_argument(
        "--r",
        nargs="+",
        type=float,
        metavar="R",
        help="with a URDF: moment arm [m] on each hand coordinate (1 with a torque [N m] "
        "in the log's force column)",
    )
    g.add_argument(
        "--stiffness",
        nargs="+",
        type=float,
        metavar="K",
        help="with a URDF: a linear spring on each hand coordinate [N m/rad]",
    )
    g.add_argument(
        "--rest", nargs="+", type=float, metavar="Q0", help="with a URDF: its rest angles [rad]"
    )
    g.add_argument(
        "--alpha", type=float, help="with a URDF: motor constant [N/A] for a current log"
    )
    g.add_argument(
        "--gravity",
        nargs=3,
        type=float,
        metavar=("GX", "GY", "GZ"),
        help="with a URDF: gravity in the base frame [m/s^2] where the log has no g_x, g_y, "
        "g_z (default 0 0 -9.81)",
    )
    default = p.get_default("method")
    if isinstance(default, str):
        p.set_defaults(method=_Default(default))


_URDF_OPTIONS = ("r", "stiffness", "rest", "alpha", "gravity")
_HYPOTHESIS_OPTIONS = ("grasp", "pads", "load")


def _given(args, names) -> list[str]:
    return [f"--{n}" for n in names if getattr(args, n, None) not in (None, False)]


def hypothesis(args):
    """The :class:`GraspHypothesis` of ``--grasp``/``--pads``/``--load``, or ``None``.

    Raises:
        ParameterError: A ``--pads`` entry that is not ``FINGER`` or ``FINGER=LINK``, or
            a mix of the two forms.
    """
    from ..estimation.shared import GraspHypothesis

    if not _given(args, _HYPOTHESIS_OPTIONS):
        return None
    pads = None
    if getattr(args, "pads", None):
        named = [p.partition("=") for p in args.pads]
        if any(not a or (sep and not b) for a, sep, b in named):
            raise ParameterError(
                f"--pads {' '.join(args.pads)}: give FINGER or FINGER=LINK entries"
            )
        with_links = {bool(sep) for _, sep, _ in named}
        if len(with_links) > 1:
            raise ParameterError(
                f"--pads {' '.join(args.pads)}: give every entry as FINGER=LINK, or every "
                "one as FINGER (on its distal phalanx)"
            )
        pads = {a: b for a, _, b in named} if True in with_links else [a for a, _, _ in named]
    load = tuple(args.load) if getattr(args, "load", None) else (0.0, 0.0, 0.0)
    return GraspHypothesis(pads=pads, load=load)


def shared_target(args):
    """The :class:`~handmodel.cli._target.Target` of ``--model`` when it is a hand whose
    fingers share a coordinate, else ``None`` (then kept on ``args.loaded_target`` for
    the other path).

    Raises:
        ParameterError: Shared-hand options given for another model.
    """
    from ._target import load_target

    target = load_target(
        args.model, getattr(args, "package_dir", ()) or (), getattr(args, "params", None)
    )
    if target.hand is not None and target.hand.shared:
        return target
    refuse_unshared(args, target)
    args.loaded_target = target
    return None


def refuse_unshared(args, target) -> None:
    """Refuse the shared-hand options for a model whose fingers share nothing.

    Raises:
        ParameterError: One of them is given (named).
    """
    if target.hand is not None and target.hand.shared:
        return
    extra = _given(args, (*_HYPOTHESIS_OPTIONS, *_URDF_OPTIONS))
    if extra:
        fix = (
            "drop the option"
            if str(args.model).lower().endswith(".toml")
            else "drop the option and give a model file (TOML: transmission, motor, "
            "elastic terms; see 'handmodel info') instead of the URDF"
        )
        raise ParameterError(
            f"{' '.join(extra)}: only for a hand whose fingers share a coordinate; "
            f"{args.model} has none ({fix})"
        )


# ---------------------------------------------------------------------- estimator
def estimator(args, target, hyp):
    """The :class:`~handmodel.estimation.shared.SharedHandEstimator` of the model file,
    or of a URDF and ``--r``/``--stiffness``/``--rest``."""
    from ..estimation.shared import SharedHandEstimator
    from ..terms.elastic import LinearSpring

    hand = target.hand
    if target.model is not None:
        extra = _given(args, _URDF_OPTIONS)
        if extra:
            raise ParameterError(
                f"{' '.join(extra)}: for a URDF; {args.model} is a model file, whose "
                "[transmission], [elastic], [motor] and [model] gravity say this"
            )
        from ..modelfile.shared_terms import shared_estimator

        return shared_estimator(target.model, hand, hyp)
    if args.r is None:
        raise ParameterError(
            f"{args.model} is a URDF: give --r R (the moment arm [m] on each of the hand's "
            f"{hand.n} coordinate(s) {', '.join(hand.coordinate_names)}), or a model file"
        )
    spring = None
    if args.stiffness is not None:
        spring = LinearSpring(args.stiffness, 0.0 if args.rest is None else args.rest)
    elif args.rest is not None:
        raise ParameterError("--rest gives a spring's rest angles: give --stiffness too")
    return SharedHandEstimator(hand, spring, args.r, hypothesis=hyp)


def _motor(args, target, log):
    from ..terms.transmission import Motor

    if log.force is not None:
        return None
    if target.model is not None:
        return target.model.motor()
    if getattr(args, "alpha", None) is None:
        raise LogFormatError(
            "the log has motor current only: give --alpha (tendon force per ampere [N/A])",
            log.path,
            "current",
        )
    return Motor(args.alpha)


def _gravity(args, target, log) -> np.ndarray:
    if log.gravity is not None:
        return log.gravity
    if target.model is not None:
        g = target.model.gravity
    else:
        g = args.gravity if getattr(args, "gravity", None) else DEFAULT_GRAVITY
    return np.tile(np.asarray(g, float), (log.n_samples, 1))


# ---------------------------------------------------------------------- estimate
def run(args, target) -> int:
    """``handmodel estimate`` on a shared hand: the forces file; the exit code."""
    from .._io import check_writable
    from ..sensing.coordinates import read_coordinate_log
    from ..sensing.logs import write_table

    check_writable(args.out, what="--out")  # before the work, not after it
    for opt, value in (("--bag", "bag"), ("--chunk-size", "chunk_size")):
        if getattr(args, value, None):
            raise ParameterError(
                f"{opt} is not available for a hand whose fingers share a coordinate "
                f"({args.model}); give its coordinate log with --log"
            )
    method = getattr(args, "method", None)
    if (method is not None and not isinstance(method, _Default)) or args.friction is not None:
        raise ParameterError(
            f"--method and --friction do not apply to {args.model}: its fingers share a "
            "coordinate, so the hand is solved as one balance (with --grasp/--pads for "
            "the grasp hypothesis)"
        )
    if not args.log:
        raise ParameterError("give the log: --log FILE (CSV or NPZ) with the coordinates")
    hyp = hypothesis(args)
    est = estimator(args, target, hyp)
    hand = target.hand
    log = read_coordinate_log(args.log, hand.coordinate_names)
    f = log.tendon_force(_motor(args, target, log))
    g = _gravity(args, target, log)
    N = log.n_samples
    blocks = []
    with bar(N, "estimating") as b:
        for s in range(0, N, SHARED_BLOCK):
            sl = slice(s, min(s + SHARED_BLOCK, N))
            res = est.estimate(log.q[sl], f[sl], g[sl])
            blocks.append(_rows(log, f, sl, res))
            if b is not None:
                b.update(sl.stop - sl.start)
    header = _header(hand, hyp is not None)
    data = np.concatenate(blocks)
    valid = data[:, header.index("valid [-]")] == 1
    under = data[:, header.index("underdetermined [-]")] == 1
    write_table(args.out, header, data, _meta(args, target, est, hyp, log))
    nbad = int(np.sum(~valid))
    print(f"{N} samples, {N - nbad} valid, {nbad} flagged invalid; wrote {args.out}")
    if under.any():
        print(
            f"{int(under.sum())} sample(s) underdetermined: the torques do not fix every "
            "force; lambda{j} is nan there and lambda{j}_min, lambda{j}_max bound it "
            "(--grasp or --pads adds the grasp hypothesis)"
        )
    return 0


def _header(hand, with_balance: bool) -> list[str]:
    m = sum(f.m for f in hand.fingers.values())
    head = ["time [s]", "force [N]", *(f"{c} [rad]" for c in hand.coordinate_names)]
    for pattern in ("lambda{} [N]", "lambda{}_min [N]", "lambda{}_max [N]", "determined{} [-]"):
        head += [pattern.format(j + 1) for j in range(m)]
    head += [
        "valid [-]",
        "underdetermined [-]",
        "consistent [-]",
        "ill_conditioned [-]",
        "out_of_limits [-]",
        "at_limit [-]",
        "condition [-]",
        "residual [N m]",
    ]
    return head + (["balance [N]"] if with_balance else [])


def _rows(log, f, sl: slice, res) -> np.ndarray:
    """One block of the forces file (columns as :func:`_header`)."""
    d = res.details
    shown = np.where(res.determined, res.forces, np.nan)
    cols = [
        log.time[sl][:, None],
        f[sl][:, None],
        log.q[sl],
        shown,
        res.force_range[..., 0],
        res.force_range[..., 1],
        res.determined.astype(float),
        res.valid.astype(float)[:, None],
        res.underdetermined.astype(float)[:, None],
        d.consistent.astype(float)[:, None],
        res.ill_conditioned.astype(float)[:, None],
        res.out_of_limits.astype(float)[:, None],
        np.any(res.at_limit != 0, axis=1).astype(float)[:, None],
        res.condition[:, None],
        np.linalg.norm(res.residual, axis=1)[:, None],
    ]
    if d.balance is not None:
        cols.append(np.linalg.norm(d.balance, axis=1)[:, None])
    return np.concatenate(cols, axis=1)


def _meta(args, target, est, hyp, log) -> dict:
    el = est.elastic
    if hyp is None:
        said = "none (the torques alone)"
    else:
        cols = hyp.columns(target.hand)
        pads = " ".join(f"{est.columns[j][0]}:{est.columns[j][1]}" for j in cols)
        said = f"grasp: pads {pads}; load {' '.join(f'{x:g}' for x in hyp.load)} N"
    return {
        "handmodel": "estimated contact forces, SI units",
        "model": str(Path(args.model)),
        "params": str(getattr(args, "params", None) or "(model file)"),
        "log": str(Path(args.log)),
        "method": "shared" if hyp is None else "shared+grasp",
        "hypothesis": said,
        "coordinates": " ".join(target.hand.coordinate_names),
        "phalanges": " ".join(target.phalanges),
        "fingers": target.describe_fingers(),
        "columns": " ".join(f"{j + 1}:{k}/{p}" for j, (k, p) in enumerate(est.columns)),
        "elastic": "none (no springs)" if el is None else type(el).__name__,
        "lambda": "normal force each phalanx exerts on the object along its palmar normal; "
        "nan where the torques (and hypothesis) do not determine it",
        "range": "lambda{j}_min, lambda{j}_max: least and greatest force over every "
        "non-negative solution",
        **{k: v for k, v in log.meta.items() if k.startswith("ros_")},
    }


# ---------------------------------------------------------------------- view
def hand_q0(hand) -> np.ndarray:
    """The hand's coordinates at mid-range [rad] (0 where a limit is missing)."""
    from ..model.shared import hand_limits

    lo, hi = hand_limits(hand.fingers, hand.indices, hand.n)
    return np.where(np.isfinite(lo + hi), 0.5 * (lo + hi), 0.0)


def trajectory(args, target, table):
    """Time [s], hand coordinates (T, n) [rad], forces (T, m) [N] and force ranges
    (T, m, 2) [N] (``None`` when every force is determined) of a shared hand's forces
    file or coordinate log.

    In a forces file, undetermined forces (``nan``) and invalid rows are drawn without
    an arrow; their ranges, where the file has them, as range bars.
    """
    import argparse

    from ..sensing.coordinates import coordinate_log

    args = argparse.Namespace() if args is None else args
    hand = target.hand
    names = hand.coordinate_names
    m = target.m
    if "lambda1" not in table.names:  # a coordinate log: estimate it
        if target.model is None:
            raise ParameterError(
                f"{table.path} is a log: estimating it needs a model file with "
                "[transmission], or pass the forces file 'handmodel estimate' writes"
            )
        log = coordinate_log(table, names)
        est = estimator(args, target, hypothesis(args))
        f = log.tendon_force(_motor(args, target, log))
        res = est.estimate(log.q, f, _gravity(args, target, log))
        ok = (res.valid | (res.underdetermined & res.details.consistent))[:, None]
        forces = np.where(res.determined & ok, np.nan_to_num(res.forces), 0.0)
        span = np.where((~res.determined & ok)[..., None], res.force_range, np.nan)
        return log.time, log.q, forces, _ranges(span)
    from .view import check_forces_file

    check_forces_file(target, table, table.path)
    for c in ("time", *names):
        if c not in table.names:
            raise LogFormatError(
                f"a shared hand's forces file needs {c!r} (the hand's coordinates "
                f"{', '.join(names)}) beside the lambda columns",
                table.path,
                c,
            )
    log = coordinate_log(_finite_only(table, ("time", *names)), names)
    forces = np.column_stack([table.column(f"lambda{j + 1}") for j in range(m)])
    ok = np.ones(len(forces), bool)
    if "valid" in table.names:  # drawn: valid rows, and underdetermined consistent ones
        ok = table.column("valid") == 1
        if {"underdetermined", "consistent"} <= set(table.names):
            ok |= (table.column("underdetermined") == 1) & (table.column("consistent") == 1)
    open_ = ~np.isfinite(forces) & ok[:, None]
    forces = np.where(ok[:, None], forces, 0.0)
    span = None
    if all(f"lambda{j + 1}_min" in table.names for j in range(m)):
        lo = np.column_stack([table.column(f"lambda{j + 1}_min") for j in range(m)])
        hi = np.column_stack([table.column(f"lambda{j + 1}_max") for j in range(m)])
        span = np.where(open_[..., None], np.stack([lo, hi], axis=-1), np.nan)
    forces = np.nan_to_num(forces, nan=0.0, posinf=0.0, neginf=0.0)
    return log.time, log.q, forces, _ranges(span)


def _finite_only(table, names):
    """The table's ``names`` columns, refused where not finite (they are drawn)."""
    for c in names:
        bad = ~np.isfinite(table.column(c))
        if bad.any():
            raise LogFormatError("is not finite", table.path, c, row=int(np.argmax(bad)) + 1)
    return table


def _ranges(span):
    """``(T, m, 2)`` ranges with ``nan`` where none is drawn, or ``None`` if none is."""
    if span is None or not np.isfinite(span).any():
        return None
    return span
