"""The ``calibrate`` sub-command: ligament parameters k, P from a free-closure log."""

from __future__ import annotations

from pathlib import Path

from .._optional import require
from ..exceptions import ModelFileError, ParameterError
from ._common import bar, load, measure
from ._target import require_sensing


def register(sub) -> None:
    """Add ``calibrate`` to ``sub``."""
    from ..sensing.filters import DEFAULT_FILTER, FILTERS

    p = sub.add_parser(
        "calibrate",
        help="identify the elastic field's parameters from a free-closure log",
        description="Fit the model file's [elastic] field to a free-closure log (the "
        "ligament's k and P, paper eq. 28; a linear spring's k and q0) and write it to a "
        "parameters file (TOML) for 'handmodel estimate --params'. The ligament's fit is "
        "eq. 28 as printed, every sample, unless --min-angle leaves the samples near a "
        "joint's lower limit out; a spring's fit leaves out the samples with a coordinate "
        "on a joint stop (its reaction is unknown). A hand's model file "
        "([hand] table) fits every finger under the one tendon force; the parameters file "
        "then runs over the hand's coordinates, fingers in order (--plot writes one PNG "
        "per finger, PLOT_<finger>.png).",
    )
    p.add_argument("--model", required=True, help="model file (TOML) of a finger or a hand")
    p.add_argument("--log", required=True, help="free-closure log (CSV or NPZ)")
    p.add_argument("--out", required=True, help="parameters file to write (TOML)")
    p.add_argument("--method", choices=("fast", "lattice"), default="fast")
    p.add_argument(
        "--filter",
        choices=FILTERS,
        default=DEFAULT_FILTER,
        help="IMU filter (ahrs: eq. 27 as printed, k_P = 1, k_I = 0)",
    )
    p.add_argument(
        "--plot", metavar="PNG", help="also save the Fig. 9 plot here (.png, .pdf, .svg)"
    )
    p.add_argument(
        "--min-angle",
        default="none",
        help="ligament: leave samples with a coordinate below this [rad] out of that "
        "joint's fit: a number, 'auto' (3 / ks, where the joint-limit factor is steep) or "
        "'none' (the default: every sample, eq. 28 as printed)",
    )
    p.set_defaults(func=run)


def min_angle(text: str):
    """``--min-angle``: a number [rad], ``"auto"`` or ``None`` (for ``"none"``).

    Raises:
        ParameterError: Anything else.
    """
    if text.lower() in ("auto", "none"):
        return None if text.lower() == "none" else "auto"
    try:
        return float(text)
    except ValueError:
        raise ParameterError(
            f"--min-angle must be a number [rad], 'auto' or 'none', got {text!r}"
        ) from None


def _fit(finger, r, q, meas, params, method: str, angle):
    from ..estimation.calibration import calibrate

    with bar(0, "lattice") as b:

        def progress(done, total):
            if b is not None:
                b.total = total
                b.update(done - b.n)

        return calibrate(
            finger,
            q,
            meas.f,
            r,
            R=params["R"],
            beta=params["beta"],
            ks=params.get("ks", 80.0),
            g=meas.g,
            method=method,
            min_angle=angle,
            progress=progress,
        )


def _fit_spring(finger, r, q, meas, table):
    from ..estimation.fit_elastic import calibrate_elastic
    from ..modelfile.elastic import elastic_field

    return calibrate_elastic(finger, q, meas.f, r, elastic_field(table), g=meas.g)


def _terms(target, params):
    """``{finger: (moment arms [m], [elastic] table)}``: the hand's split per finger."""
    model = target.model
    if target.hand is None:
        ((name, _),) = target.fingers.items()
        return {name: (model.transmission(), params)}
    from ..modelfile.hand_terms import split_elastic, split_transmission

    r = split_transmission(model, target.hand)
    tables = split_elastic(model, target.hand, params)
    return {k: (r[k], tables[k]) for k in target.fingers}


def _plot_path(path: str, finger: str, hand: bool) -> str:
    if not hand:
        return path
    p = Path(path)
    return str(p.with_name(f"{p.stem}_{finger}{p.suffix or '.png'}"))


def run(args) -> int:
    """Fit, write the parameters file (and the plot); returns the exit code."""
    from .. import modelfile
    from .._io import check_writable
    from .._optional import figure_format
    from ..modelfile.elastic import elastic_table
    from ..modelfile.hand_terms import join_elastic

    check_writable(args.out, what="--out")  # both targets before any work or any write
    if args.plot:
        require("matplotlib", "plot", "handmodel calibrate --plot")
        figure_format(args.plot, "--plot")
        check_writable(args.plot, what="--plot")
    angle = min_angle(args.min_angle)
    target, log = load(args)
    if log.theta is None:  # postures from the IMUs: the filter's package is needed
        require_sensing("calibrate", args.filter)
    params = target.model.elastic_params
    kind = None if params is None else params.get("type")
    if kind not in ("softhand_ligament", "linear_spring", "custom"):
        raise ModelFileError(
            f"{args.model}: calibration needs an [elastic] table: type 'softhand_ligament' "
            "giving R [m] and beta [rad] (k and P are the unknowns; any starting values "
            "do), type 'linear_spring' (k [N m/rad] and q0 [rad] are the unknowns), or "
            "type 'custom' with [elastic.params] (their starting values)"
        )
    terms = _terms(target, params)
    meas = measure(target, log, args.filter)
    cs = target.coordinate_slices
    if kind == "softhand_ligament":
        cals = {
            k: _fit(f, terms[k][0], meas.q[:, cs[k]], meas, terms[k][1], args.method, angle)
            for k, f in target.fingers.items()
        }
        units = "k [N/m], P [-], R [m], beta [rad], ks [1/rad]"
    else:
        cals = {
            k: _fit_spring(f, terms[k][0], meas.q[:, cs[k]], meas, terms[k][1])
            for k, f in target.fingers.items()
        }
        units = (
            "k [N m/rad], q0 [rad]"
            if kind == "linear_spring"
            else f"[elastic.params] in the units {params['callable']} expects"
        )
    values = list(cals.values())
    info = {
        "method": values[0].method,
        "log": str(Path(args.log)),
        "samples": int(log.n_samples),
        "samples_used": [int(v) for c in values for v in c.used.sum(axis=0)],
        "posture": meas.source,
        "cost": float(sum(c.cost for c in values)),
        "rms": [float(v) for c in values for v in c.rms],
        "max_error": float(max(c.max_error for c in values)),
        "units": units + ", cost [N^2 m^2], rms [N m]",
    }
    if kind == "softhand_ligament":
        info["at_bound"] = [bool(v) for c in values for v in c.at_bound]
    if target.hand is not None:
        info["fingers"] = target.describe_fingers()
    elastic = join_elastic({k: elastic_table(c.elastic) for k, c in cals.items()})
    modelfile.save_params(args.out, elastic, info)
    hand = target.hand is not None
    for k, c in cals.items():
        if args.plot:
            path = _plot_path(args.plot, k, hand)
            c.plot(path, time=meas.time, names=target.fingers[k].coordinate_names)
        print(f"finger {k}:\n{c.summary()}" if hand else c.summary())
    print(f"wrote {args.out}")
    return 0
