"""The ``estimate`` sub-command: the contact force on each phalanx for every log sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..estimation.methods import method_names
from ..exceptions import LogFormatError, ModelFileError, ParameterError
from . import _shared
from ._common import BLOCK, bar, load, measure, method_options
from ._target import estimate, require_sensing

#: The method ``estimate`` runs unless ``--method`` says otherwise.
DEFAULT_METHOD = "auto"


def register(sub) -> None:
    """Add ``estimate`` to ``sub``."""
    from ..sensing.filters import DEFAULT_FILTER, FILTERS

    p = sub.add_parser(
        "estimate",
        help="estimate contact forces for every sample of a log",
        description="Posture and tendon force from a log, then the contact force on each "
        "phalanx; writes a CSV with one row per log sample (invalid samples flagged: "
        "valid = 0, and their forces may be nan or their residual inf; consistent = 0 "
        "where the forces leave more than 10 percent of the joint torques unexplained, e.g. "
        "a clipped paper estimate). "
        "A hand's model file ([hand] table) estimates every finger under the one tendon "
        "force; its log and forces file number the phalanges across the hand.",
    )
    p.add_argument("--model", required=True, help="model file (TOML) of a finger or a hand")
    p.add_argument("--params", help="parameters file from 'handmodel calibrate' (TOML)")
    p.add_argument("--log", help="log (CSV or NPZ); or --bag")
    p.add_argument(
        "--bag",
        help="ROS 2 bag folder (sqlite3 or MCAP) or ROS 1 .bag file instead of --log "
        "(needs handmodel[ros]); with --joints and --current",
    )
    p.add_argument("--joints", metavar="TOPIC", help="sensor_msgs/JointState topic of --bag")
    p.add_argument(
        "--current",
        metavar="TOPIC/FIELD",
        help="motor current [A] in --bag, e.g. /motor/current/data; interpolated onto the "
        "joint-state stamps",
    )
    p.add_argument("--out", required=True, help="forces file to write (CSV, or .npz)")
    p.add_argument(
        "--method",
        choices=method_names(),
        default=DEFAULT_METHOD,
        help=f"estimation method (see handmodel.estimation.methods); default "
        f"{DEFAULT_METHOD}: the posterior over contact explanations, since nothing says "
        "the paper's hypotheses (one normal force per phalanx at its anchor point) hold "
        "on a log; --method paper for the paper's estimator, eq. (19) (the default of "
        "the library's ContactEstimator)",
    )
    p.add_argument(
        "--friction",
        type=float,
        metavar="MU",
        help="friction coefficient of the contacts (needed by --method friction_cone)",
    )
    p.add_argument("--filter", choices=FILTERS, default=DEFAULT_FILTER, help="IMU filter")
    p.add_argument(
        "--chunk-size",
        type=int,
        metavar="N",
        help="read, estimate and write an encoder log N samples at a time (bounded "
        "memory for long logs; the forces file is the same)",
    )
    p.add_argument(
        "--temporal",
        choices=("smooth", "filter"),
        help="with --method auto: the log is one grasp in time order whose contact "
        "explanation (which phalanges touch, where) persists between samples: 'smooth' "
        "weighs each sample by the whole log, 'filter' by the samples up to it (as a "
        "stream); the sample interval from the log's time column",
    )
    p.add_argument(
        "--hazard",
        type=float,
        metavar="RATE",
        help="with --temporal: rate of changes of the contact explanation [1/s] "
        f"(default {DEFAULT_HAZARD:g}; inf: every sample on its own)",
    )
    _shared.add_arguments(p)
    p.set_defaults(func=run)


#: The ``--hazard`` of ``--temporal`` unless given [1/s].
DEFAULT_HAZARD = 1.0


def _check_temporal(args) -> None:
    """``--temporal`` and ``--hazard`` together, with ``auto`` on a whole log."""
    temporal = getattr(args, "temporal", None)
    if temporal is None:
        if getattr(args, "hazard", None) is not None:
            raise ParameterError("--hazard sets the --temporal prior: add --temporal smooth")
        return
    if args.method != "auto":
        raise ParameterError(
            f"--temporal is a prior of --method auto, not of --method {args.method}: drop one"
        )
    if getattr(args, "chunk_size", None) is not None:
        raise ParameterError(
            "--temporal weighs the samples of the whole log together: drop --chunk-size"
        )


def temporal_prior(args, time: np.ndarray):
    """The :class:`~handmodel.estimation.temporal.TemporalPrior` of ``--temporal`` on a
    log of sample times ``time`` [s] (its interval: their median step), or ``None``.

    Raises:
        LogFormatError: Fewer than two samples, or times that do not increase.
    """
    if getattr(args, "temporal", None) is None:
        return None
    from ..estimation.temporal import TemporalPrior

    step = np.diff(np.asarray(time, float))
    if len(step) == 0:
        raise LogFormatError(
            "--temporal weighs a log's samples together; this log has one sample: drop --temporal"
        )
    if not np.all(step > 0):  # the log readers refuse these already: a log built in code
        bad = int(np.flatnonzero(~(step > 0))[0]) + 1
        raise LogFormatError(
            f"--temporal needs the log's 'time [s]' column to increase (sample {bad} "
            "does not): fix the log's time stamps"
        )
    hazard = DEFAULT_HAZARD if args.hazard is None else args.hazard
    return TemporalPrior(float(hazard), float(np.median(step)), args.temporal)


def forces_table(target, meas, est, rows=slice(None)) -> tuple[list[str], np.ndarray]:
    """Header and data of the forces file: one row per sample.

    Args:
        target: The finger or hand (:class:`~handmodel.cli._target.Target`); phalanx
            ``j`` runs over every finger's phalanges, fingers in order.
        meas: The :class:`~handmodel.sensing.chain.Measurements` of the log.
        est: The :class:`~handmodel.cli._target.Combined` estimate of samples ``rows``.
        rows: Which samples of ``meas`` ``est`` covers.
    """
    m = target.m
    cols: list[tuple[str, np.ndarray]] = [
        ("time [s]", meas.time[rows]),
        ("force [N]", meas.f[rows]),
    ]
    cols += [(f"theta{j + 1} [rad]", meas.theta[rows, j]) for j in range(m)]
    cols += [(f"lambda{j + 1} [N]", est.forces[:, j]) for j in range(m)]
    cols += [(f"raw{j + 1} [N]", est.raw[:, j]) for j in range(m)]
    cols += [
        ("valid [-]", est.valid.astype(float)),
        ("consistent [-]", est.consistent.astype(float)),
        ("ill_conditioned [-]", est.ill_conditioned.astype(float)),
        ("out_of_limits [-]", est.out_of_limits.astype(float)),
        ("at_limit [-]", est.at_limit.astype(float)),
        ("clipped [-]", est.clipped.astype(float)),
        ("condition [-]", est.condition),
        ("residual [N m]", est.residual),
    ]
    return [c[0] for c in cols], np.column_stack([c[1] for c in cols])


def _estimate_blocks(
    target, meas, estimators, n: int, block: int = BLOCK
) -> tuple[list[str], np.ndarray, int]:
    """Header, rows and invalid count, estimating ``block`` samples at a time."""
    header: list[str] = []
    blocks: list[np.ndarray] = []
    nbad = 0
    with bar(n, "estimating") as b:
        for s in range(0, n, max(block, 1)):
            sl = slice(s, min(s + block, n))
            res = estimate(target, estimators, meas.q[sl], meas.f[sl], meas.g[sl])
            header, rows = forces_table(target, meas, res, sl)
            blocks.append(rows)
            nbad += int(np.sum(~res.valid))
            if b is not None:
                b.update(sl.stop - sl.start)
    return header, np.concatenate(blocks), nbad


def run(args) -> int:
    """Estimate every sample and write the forces file; returns the exit code."""
    from .._io import check_writable
    from ..sensing.logs import write_table

    _check_temporal(args)
    shared = _shared.shared_target(args)  # one motor across fingers: its own path
    if shared is not None:
        if getattr(args, "temporal", None) is not None:
            raise ParameterError(
                f"--temporal is a prior of --method auto; {args.model}'s fingers share "
                "one motor and are estimated together: drop --temporal"
            )
        return _shared.run(args, shared)
    check_writable(args.out, what="--out")  # before the work, not after it
    if getattr(args, "chunk_size", None) is not None:
        from ._chunked import run_chunked

        return run_chunked(args, _meta)
    target, log = load(args)
    if log.theta is None:  # postures from the IMUs: the filter's package is needed
        require_sensing("estimate", args.filter)
    if target.model.elastic_params is None:
        raise ModelFileError(
            f"{args.model}: no [elastic] table; pass --params PARAMS.toml from "
            "'handmodel calibrate'"
        )
    options = method_options(args)
    meas = measure(target, log, args.filter)
    temporal = temporal_prior(args, meas.time)
    if temporal is not None:
        options["temporal"] = temporal
    estimators = target.estimators(args.method, **options)
    N = log.n_samples
    # a temporal prior weighs the whole log at once
    block = BLOCK if temporal is None else N
    header, data, nbad = _estimate_blocks(target, meas, estimators, N, block)
    meta = _meta(args, target, log.meta, meas.source, estimators)
    if temporal is not None:
        meta["temporal"] = f"{temporal.mode}, hazard {temporal.hazard:g} 1/s, dt {temporal.dt:g} s"
    write_table(args.out, header, data, meta)
    valid = data[:, header.index("valid [-]")] == 1
    loose = int(np.sum(valid & (data[:, header.index("consistent [-]")] != 1)))
    report(N, nbad, loose, args.out)
    return 0


def report(n: int, invalid: int, inconsistent: int, out) -> None:
    """The line ``estimate`` prints: samples, valid and invalid ones, the file written;
    then the valid samples whose forces do not explain their torques, if any."""
    print(f"{n} samples, {n - invalid} valid, {invalid} flagged invalid; wrote {out}")
    if inconsistent:
        print(
            f"{inconsistent} valid sample(s) not consistent (consistent = 0): their forces "
            "leave more than 10 % of the joint torques unexplained, so the method's "
            "hypotheses do not hold there (e.g. a force clipped at zero)"
        )


def _meta(args, target, log_meta, source: str, estimators=None) -> dict:
    """The forces file's metadata; with ``estimators`` (``{finger: ContactEstimator}``)
    also the method's options and, for ``auto``, the prior of every finger."""
    return {
        "handmodel": "estimated contact forces, SI units",
        "model": str(Path(args.model)),
        "params": str(args.params or "(model file)"),
        "log": str(Path(args.log or args.bag)),
        "method": args.method,
        "posture": source,
        "phalanges": " ".join(target.phalanges),
        "fingers": target.describe_fingers(),
        "lambda": "normal force each phalanx exerts on the object along its palmar normal",
        **({} if estimators is None else method_meta(estimators)),
        "consistent": "1 where the forces leave at most 10 percent of the joint torques "
        "unexplained (Estimate.consistent); valid says the method could solve the sample",
        **{k: v for k, v in log_meta.items() if k.startswith("ros_")},
    }


def method_meta(estimators) -> dict[str, str]:
    """``method_options`` (the method's options, as the estimators use them) and, for
    ``auto``, ``prior``: the prior of each finger (``finger: description; ...``)."""
    from ..estimation.methods import get_method
    from ..estimation.methods.auto import chosen_prior

    first = next(iter(estimators.values()))
    names = get_method(first.method).option_names
    shown = []
    for name in names:
        value = first.options[name]
        if name == "prior" and not (value is None or isinstance(value, str)):
            value = "ContactPrior"  # a prior object or file: described under "prior"
        shown.append(f"{name}={value!r}")
    out = {"method_options": " ".join(shown) or "(none)"}
    if first.method == "auto":
        out["prior"] = "; ".join(
            f"{k}: {chosen_prior(e.finger, e.options['prior'])[1]}" for k, e in estimators.items()
        )
    return out
