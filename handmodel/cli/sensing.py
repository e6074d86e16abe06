"""Sub-commands ``calibrate``, ``estimate`` and ``info``."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import numpy as np

from ..exceptions import FingerError, HandModelError, ModelFileError, ParameterError

#: Samples per estimation block (progress granularity, memory).
BLOCK = 20000


def register(sub) -> None:
    """Add ``calibrate``, ``estimate`` and ``info`` to ``sub``."""
    from ..estimation.methods import method_names
    from ..sensing.filters import DEFAULT_FILTER, FILTERS

    p = sub.add_parser(
        "calibrate",
        help="identify the ligament parameters k, P from a free-closure log",
        description="Fit k and P (paper eq. 28) to a free-closure log and write them to a "
        "parameters file (TOML) for 'handmodel estimate --params'.",
    )
    p.add_argument("--model", required=True, help="model file (TOML)")
    p.add_argument("--log", required=True, help="free-closure log (CSV or NPZ)")
    p.add_argument("--out", required=True, help="parameters file to write (TOML)")
    p.add_argument("--method", choices=("fast", "lattice"), default="fast")
    p.add_argument("--filter", choices=FILTERS, default=DEFAULT_FILTER, help="IMU filter")
    p.add_argument("--plot", metavar="PNG", help="also save the Fig. 9 plot here")
    p.add_argument(
        "--min-angle",
        default="auto",
        help="leave samples with a coordinate below this [rad] out of that joint's fit: "
        "a number, 'auto' (3 / ks, the default) or 'none'",
    )
    p.set_defaults(func=_calibrate)

    p = sub.add_parser(
        "estimate",
        help="estimate contact forces for every sample of a log",
        description="Posture and tendon force from a log, then the contact force on each "
        "phalanx; writes a CSV with one row per log sample (invalid samples flagged).",
    )
    p.add_argument("--model", required=True, help="model file (TOML)")
    p.add_argument("--params", help="parameters file from 'handmodel calibrate' (TOML)")
    p.add_argument("--log", required=True, help="log (CSV or NPZ)")
    p.add_argument("--out", required=True, help="forces file to write (CSV, or .npz)")
    p.add_argument(
        "--method",
        choices=method_names(),
        default="paper",
        help="estimation method (handmodel.estimation.methods)",
    )
    p.add_argument(
        "--friction",
        type=float,
        help="friction coefficient mu for friction_cone (required) and located",
    )
    p.add_argument("--filter", choices=FILTERS, default=DEFAULT_FILTER, help="IMU filter")
    p.set_defaults(func=_estimate)

    p = sub.add_parser(
        "info",
        help="list the finger(s), couplings, phalanges and contacts of a URDF or model file",
    )
    p.add_argument("path", help="a .urdf file or a model file (.toml)")
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="folder for package:// paths (meshes); repeatable",
    )
    p.set_defaults(func=_info)


# ---------------------------------------------------------------------- helpers
@contextlib.contextmanager
def _bar(total: int, desc: str):
    """A tqdm progress bar on a terminal, else nothing."""
    try:
        from tqdm import tqdm
    except ImportError:
        yield None
        return
    with tqdm(total=total, desc=desc, unit="sample", disable=None, file=sys.stderr) as bar:
        yield bar


def _load(args):
    from .. import modelfile
    from ..sensing.logs import read_log

    model = modelfile.load(args.model)
    if getattr(args, "params", None):
        model = model.with_elastic(modelfile.load_params(args.params)["elastic"])
    finger = model.finger()
    log = read_log(args.log)
    return model, finger, log


def _measure(model, finger, log, filt):
    from ..sensing.chain import measurements

    motor = model.motor() if log.force is None else None
    with _bar(log.n_samples, "filtering") as bar:
        progress = None if bar is None else (lambda n: bar.update(n - bar.n))
        meas = measurements(
            finger, log, motor=motor, g_base=model.gravity, filter=filt, progress=progress
        )
        if bar is not None:
            bar.update(log.n_samples - bar.n)
    return meas


# ---------------------------------------------------------------------- calibrate
def _min_angle(text: str):
    if text.lower() in ("auto", "none"):
        return None if text.lower() == "none" else "auto"
    try:
        return float(text)
    except ValueError:
        raise ParameterError(
            f"--min-angle must be a number [rad], 'auto' or 'none', got {text!r}"
        ) from None


def _calibrate(args) -> int:
    from .. import modelfile
    from ..estimation.calibration import calibrate

    model, finger, log = _load(args)
    params = model.elastic_params
    if params is None or params.get("type") != "softhand_ligament":
        raise ModelFileError(
            f"{args.model}: calibration needs an [elastic] table of type "
            "'softhand_ligament' giving R [m] and beta [rad] (k and P are the unknowns; "
            "any starting values do)"
        )
    min_angle = _min_angle(args.min_angle)
    meas = _measure(model, finger, log, args.filter)
    with _bar(0, "lattice") as bar:

        def progress(done, total):
            if bar is not None:
                bar.total = total
                bar.update(done - bar.n)

        cal = calibrate(
            finger,
            meas.q,
            meas.f,
            model.transmission(),
            R=params["R"],
            beta=params["beta"],
            ks=params.get("ks", 80.0),
            g=meas.g,
            method=args.method,
            min_angle=min_angle,
            progress=progress,
        )
    info = {
        "method": cal.method,
        "log": str(Path(args.log)),
        "samples": int(log.n_samples),
        "samples_used": [int(v) for v in cal.used.sum(axis=0)],
        "posture": meas.source,
        "cost": cal.cost,
        "rms": [float(v) for v in cal.rms],
        "max_error": cal.max_error,
        "at_bound": [bool(v) for v in cal.at_bound],
        "units": "k [N/m], P [-], R [m], beta [rad], ks [1/rad], cost [N^2 m^2], rms [N m]",
    }
    modelfile.save_params(args.out, cal.elastic, info)
    if args.plot:
        cal.plot(args.plot, time=meas.time, names=finger.coordinate_names)
    print(cal.summary())
    print(f"wrote {args.out}")
    return 0


# ---------------------------------------------------------------------- estimate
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
        ("residual [N m]", np.linalg.norm(est.residual, axis=1)),
    ]
    return [c[0] for c in cols], np.column_stack([c[1] for c in cols])


def _estimate(args) -> int:
    from ..sensing.logs import write_table

    model, finger, log = _load(args)
    if model.elastic_params is None:
        raise ModelFileError(
            f"{args.model}: no [elastic] table; pass --params PARAMS.toml from "
            "'handmodel calibrate'"
        )
    meas = _measure(model, finger, log, args.filter)
    est = model.estimator(args.method, finger=finger, friction=args.friction)
    N = log.n_samples
    header, blocks, nbad = None, [], 0
    with _bar(N, "estimating") as bar:
        for s in range(0, N, BLOCK):
            sl = slice(s, min(s + BLOCK, N))
            res = est.estimate(meas.q[sl], meas.f[sl], g=meas.g[sl])
            header, rows = forces_table(finger, meas, res, sl)
            blocks.append(rows)
            nbad += int(np.sum(~res.valid))
            if bar is not None:
                bar.update(sl.stop - sl.start)
    data = np.concatenate(blocks)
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


# ---------------------------------------------------------------------- info
def _chains(robot) -> list[list[str]]:
    """Every root-to-leaf path's movable joints (a hand's fingers)."""
    from ..description import urdf as _urdf

    out: list[list[str]] = []

    def walk(link, acc):
        kids = robot.child_joints(link)
        if not kids:
            if acc:
                out.append(acc)
            return
        for j in kids:
            walk(j.child, acc + ([j.name] if j.type in _urdf.MOVABLE_TYPES else []))

    walk(robot.root_link, [])
    unique = []
    for c in out:
        if c not in unique:
            unique.append(c)
    return unique


def describe(finger) -> str:
    """A plain-text description of a finger."""
    lines = [f"finger {finger.name!r}: {finger.n} coordinate(s), {finger.m} phalanges"]
    lines.append("  coordinates [rad]: " + ", ".join(finger.coordinate_names))
    cp = finger.coupling
    lines.append("  coupling q_full = S q + c:")
    held = 0
    for i, j in enumerate(cp.joint_names):
        row = cp.S[i]
        nz = np.flatnonzero(np.abs(row) > 0)
        if len(nz) == 0:
            held += 1
        else:
            terms = " + ".join(f"{row[k]:.6g} * {cp.coordinate_names[k]}" for k in nz)
            off = f" + {cp.c[i]:.6g}" if cp.c[i] else ""
            lines.append(f"    {j} = {terms}{off}")
    if held:
        lines.append(f"    ({held} other model joint(s) held fixed)")
    lines.append("  phalanges (link frame; length [m], mass [kg]):")
    for p, c, mass in zip(finger.phalanx_info, finger.contacts, finger.masses):
        lines.append(f"    {p.link}: joint {p.joint}, length {p.length:.6g}, mass {mass:.4g}")
        lines.append(
            f"      contact point {np.round(c.point, 6).tolist()} [m], direction "
            f"{np.round(c.direction, 6).tolist()}"
        )
    lo, hi = finger.lower, finger.upper
    lines.append(
        "  limits [rad]: "
        + ", ".join(f"{n}: [{a:.4g}, {b:.4g}]" for n, a, b in zip(finger.coordinate_names, lo, hi))
    )
    return "\n".join(lines)


def _hand_fingers(robot, path):
    """The fingers of a hand URDF (``None`` if it cannot be read as a hand)."""
    try:
        from ..model.hand import Hand

        hand = Hand.from_description(robot)
    except (ImportError, HandModelError):
        return None
    print(f"URDF {path}: a hand with {len(hand.fingers)} finger(s) leaving {list(hand.palms)}")
    if hand.locked:
        held = ", ".join(f"{j} = {v:.4g}" for j, v in hand.locked.items())
        print(f"held joints [rad]: {held}")
    for name, f in hand.fingers.items():
        f.name = name
    return list(hand.fingers.values())


def _info_hand(model, path) -> int:
    """``info`` for a model file with a ``[hand]`` table: every finger of the hand."""
    hand = model.hand()
    print(
        f"model file {path}: URDF {model.urdf}, a hand with {len(hand.fingers)} finger(s) "
        f"leaving {list(hand.palms)}"
    )
    if hand.locked:
        held = ", ".join(f"{j} = {v:.4g}" for j, v in hand.locked.items())
        print(f"held joints [rad]: {held}")
    if hand.inputs:
        print("input joints [rad]: " + ", ".join(f"{j} = {v:.4g}" for j, v in hand.inputs.items()))
    if model.masses:
        print(f"masses replaced [kg]: {len(model.masses)} link(s)")
    for name, f in hand.fingers.items():
        f.name = name
        print(describe(f))
    return 0


def _info(args) -> int:
    from .. import modelfile
    from ..description import urdf as _urdf
    from ..model.finger import Finger

    path = Path(args.path)
    if path.suffix.lower() == ".toml":
        model = modelfile.load(path)
        if model.hand_table is not None:
            return _info_hand(model, path)
        finger = model.finger()
        print(f"model file {path}: URDF {model.urdf}")
        print(describe(finger))
        print(f"  transmission r [m]: {list(model.r) if model.r else '(none)'}")
        print(f"  motor alpha [N/A]: {model.alpha if model.alpha else '(none)'}")
        if model.elastic_params:
            ep = {k: v for k, v in model.elastic_params.items()}
            print(f"  elastic: {ep}")
        return 0
    robot = _urdf.load(path, args.package_dir or None)
    fingers = None
    try:
        fingers = [Finger.from_description(robot, name=robot.urdf.robot.name)]
        print(f"URDF {path}: one finger")
    except FingerError:
        fingers = _hand_fingers(robot, path)
    if fingers is None:
        chains = _chains(robot)
        print(f"URDF {path}: {len(chains)} serial chain(s) from {robot.root_link!r}")
        fingers = []
        for c in chains:
            try:
                fingers.append(Finger.from_description(robot, chain=c, name=c[-1]))
            except HandModelError as e:
                print(f"chain ending at {c[-1]!r} ({len(c)} joints): not a finger: {e}")
    for f in fingers:
        print(describe(f))
    if not fingers:
        raise ParameterError(f"{path}: no planar finger found")
    return 0
