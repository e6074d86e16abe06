"""The ``estimate`` sub-command: the contact force on each phalanx for every log sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..estimation.methods import method_names
from ..exceptions import ModelFileError
from ._common import BLOCK, bar, load, measure


def register(sub) -> None:
    """Add ``estimate`` to ``sub``."""
    from ..sensing.filters import DEFAULT_FILTER, FILTERS

    p = sub.add_parser(
        "estimate",
        help="estimate contact forces for every sample of a log",
        description="Posture and tendon force from a log, then the contact force on each "
        "phalanx; writes a CSV with one row per log sample (invalid samples flagged: "
        "valid = 0, and their forces may be nan or their residual inf).",
    )
    p.add_argument("--model", required=True, help="model file (TOML)")
    p.add_argument("--params", help="parameters file from 'handmodel calibrate' (TOML)")
    p.add_argument("--log", required=True, help="log (CSV or NPZ)")
    p.add_argument("--out", required=True, help="forces file to write (CSV, or .npz)")
    p.add_argument(
        "--method",
        choices=method_names(),
        default="paper",
        help="estimation method (see handmodel.estimation.methods)",
    )
    p.add_argument(
        "--friction",
        type=float,
        metavar="MU",
        help="friction coefficient of the contacts (needed by --method friction_cone)",
    )
    p.add_argument("--filter", choices=FILTERS, default=DEFAULT_FILTER, help="IMU filter")
    p.set_defaults(func=run)


def forces_table(finger, meas, est, rows=slice(None)) -> tuple[list[str], np.ndarray]:
    """Header and data of the forces file: one row per sample.

    Args:
        finger: The finger.
        meas: The :class:`~handmodel.sensing.chain.Measurements` of the log.
        est: The batched :class:`~handmodel.estimation.estimator.Estimate` of samples ``rows``.
        rows: Which samples of ``meas`` ``est`` covers.
    """
    m = finger.m
    cols: list[tuple[str, np.ndarray]] = [
        ("time [s]", meas.time[rows]),
        ("force [N]", meas.f[rows]),
    ]
    cols += [(f"theta{j + 1} [rad]", meas.theta[rows, j]) for j in range(m)]
    cols += [(f"lambda{j + 1} [N]", est.forces[:, j]) for j in range(m)]
    cols += [(f"raw{j + 1} [N]", est.raw[:, j]) for j in range(m)]
    cols += [
        ("valid [-]", est.valid.astype(float)),
        ("ill_conditioned [-]", est.ill_conditioned.astype(float)),
        ("out_of_limits [-]", est.out_of_limits.astype(float)),
        ("clipped [-]", np.any(est.clipped, axis=1).astype(float)),
        ("condition [-]", est.condition),
        ("residual [N m]", est.residual_norm),
    ]
    return [c[0] for c in cols], np.column_stack([c[1] for c in cols])


def _estimate_blocks(finger, meas, est, n: int) -> tuple[list[str], np.ndarray, int]:
    """Header, rows and invalid count, estimating :data:`BLOCK` samples at a time."""
    header, blocks, nbad = [], [], 0
    with bar(n, "estimating") as b:
        for s in range(0, n, BLOCK):
            sl = slice(s, min(s + BLOCK, n))
            res = est.estimate(meas.q[sl], meas.f[sl], g=meas.g[sl])
            header, rows = forces_table(finger, meas, res, sl)
            blocks.append(rows)
            nbad += int(np.sum(~res.valid))
            if b is not None:
                b.update(sl.stop - sl.start)
    return header, np.concatenate(blocks), nbad


def run(args) -> int:
    """Estimate every sample and write the forces file; returns the exit code."""
    from .._io import check_writable
    from ..sensing.logs import write_table

    check_writable(args.out, what="--out")  # before the work, not after it
    model, finger, log = load(args)
    if model.elastic_params is None:
        raise ModelFileError(
            f"{args.model}: no [elastic] table; pass --params PARAMS.toml from "
            "'handmodel calibrate'"
        )
    meas = measure(model, finger, log, args.filter)
    options = {} if args.friction is None else {"friction": args.friction}
    est = model.estimator(args.method, finger=finger, **options)
    N = log.n_samples
    header, data, nbad = _estimate_blocks(finger, meas, est, N)
    meta = {
        "handmodel": "estimated contact forces, SI units",
        "model": str(Path(args.model)),
        "params": str(args.params or "(model file)"),
        "log": str(Path(args.log)),
        "method": args.method,
        "posture": meas.source,
        "phalanges": " ".join(finger.phalanges),
        "lambda": "normal force each phalanx exerts on the object along its palmar normal",
    }
    write_table(args.out, header, data, meta)
    print(f"{N} samples, {N - nbad} valid, {nbad} flagged invalid; wrote {args.out}")
    return 0
