"""The ``calibrate`` sub-command: ligament parameters k, P from a free-closure log."""

from __future__ import annotations

from pathlib import Path

from ..exceptions import ModelFileError, ParameterError
from ._common import bar, load, measure


def register(sub) -> None:
    """Add ``calibrate`` to ``sub``."""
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
    p.add_argument(
        "--plot", metavar="PNG", help="also save the Fig. 9 plot here (.png, .pdf, .svg)"
    )
    p.add_argument(
        "--min-angle",
        default="auto",
        help="leave samples with a coordinate below this [rad] out of that joint's fit: "
        "a number, 'auto' (3 / ks, the default) or 'none'",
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


def _fit(finger, model, meas, params, method: str, angle):
    from ..estimation.calibration import calibrate

    with bar(0, "lattice") as b:

        def progress(done, total):
            if b is not None:
                b.total = total
                b.update(done - b.n)

        return calibrate(
            finger,
            meas.q,
            meas.f,
            model.transmission(),
            R=params["R"],
            beta=params["beta"],
            ks=params.get("ks", 80.0),
            g=meas.g,
            method=method,
            min_angle=angle,
            progress=progress,
        )


def run(args) -> int:
    """Fit, write the parameters file (and the plot); returns the exit code."""
    from .. import modelfile
    from .._io import check_writable
    from .._optional import figure_format

    check_writable(args.out, what="--out")  # both targets before any work or any write
    if args.plot:
        figure_format(args.plot, "--plot")
        check_writable(args.plot, what="--plot")
    model, finger, log = load(args)
    params = model.elastic_params
    if params is None or params.get("type") != "softhand_ligament":
        raise ModelFileError(
            f"{args.model}: calibration needs an [elastic] table of type "
            "'softhand_ligament' giving R [m] and beta [rad] (k and P are the unknowns; "
            "any starting values do)"
        )
    angle = min_angle(args.min_angle)
    meas = measure(model, finger, log, args.filter)
    cal = _fit(finger, model, meas, params, args.method, angle)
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
