"""The ``calibrate`` sub-command: the elastic field's parameters from a free-closure log.

A ``softhand_ligament`` field is fitted by :func:`~handmodel.estimation.calibration.calibrate`
(``--method fast`` or ``lattice``), a ``linear_spring`` by the exact linear least
squares of :func:`~handmodel.estimation.fit_elastic.calibrate_elastic`.
"""

from __future__ import annotations

from pathlib import Path

from ..exceptions import ModelFileError, ParameterError
from ._common import bar, load, measure


def register(sub) -> None:
    """Add ``calibrate`` to ``sub``."""
    from ..sensing.filters import DEFAULT_FILTER, FILTERS

    p = sub.add_parser(
        "calibrate",
        help="identify the elastic field's parameters from a free-closure log",
        description="Fit the model file's [elastic] field to a free-closure log (the "
        "ligament's k and P, paper eq. 28; a linear spring's k and q0) and write it to a "
        "parameters file (TOML) for 'handmodel estimate --params'. Samples with a "
        "coordinate on a joint stop are left out of that coordinate's fit.",
    )
    p.add_argument("--model", required=True, help="model file (TOML)")
    p.add_argument("--log", required=True, help="free-closure log (CSV or NPZ)")
    p.add_argument("--out", required=True, help="parameters file to write (TOML)")
    p.add_argument(
        "--method",
        choices=("fast", "lattice"),
        default="fast",
        help="ligament only: exact structured fit (fast) or the paper's lattice",
    )
    p.add_argument("--filter", choices=FILTERS, default=DEFAULT_FILTER, help="IMU filter")
    p.add_argument("--plot", metavar="PNG", help="also save the Fig. 9 plot here")
    p.add_argument(
        "--min-angle",
        default="auto",
        help="ligament only: leave samples with a coordinate below this [rad] out of that "
        "joint's fit: a number, 'auto' (3 / ks, the default) or 'none'",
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


def _fit_spring(finger, model, meas):
    from ..estimation.fit_elastic import calibrate_elastic

    return calibrate_elastic(
        finger, meas.q, meas.f, model.transmission(), model.elastic(), g=meas.g
    )


def run(args) -> int:
    """Fit, write the parameters file (and the plot); returns the exit code."""
    from .. import modelfile

    model, finger, log = load(args)
    params = model.elastic_params
    kind = None if params is None else params.get("type")
    if kind not in ("softhand_ligament", "linear_spring"):
        raise ModelFileError(
            f"{args.model}: calibration needs an [elastic] table: type 'softhand_ligament' "
            "giving R [m] and beta [rad] (k and P are the unknowns; any starting values "
            "do), or type 'linear_spring' (k [N m/rad] and q0 [rad] are the unknowns)"
        )
    angle = min_angle(args.min_angle)
    meas = measure(model, finger, log, args.filter)
    info: dict = {"log": str(Path(args.log)), "samples": int(log.n_samples)}
    if kind == "softhand_ligament":
        cal = _fit(finger, model, meas, params, args.method, angle)
        info["at_bound"] = [bool(v) for v in cal.at_bound]
        units = "k [N/m], P [-], R [m], beta [rad], ks [1/rad]"
    else:
        cal = _fit_spring(finger, model, meas)
        units = "k [N m/rad], q0 [rad]"
    info = {
        "method": cal.method,
        **info,
        "samples_used": [int(v) for v in cal.used.sum(axis=0)],
        "posture": meas.source,
        "cost": cal.cost,
        "rms": [float(v) for v in cal.rms],
        "max_error": cal.max_error,
        "units": units + ", cost [N^2 m^2], rms [N m]",
    }
    modelfile.save_params(args.out, cal.elastic, info)
    if args.plot:
        cal.plot(args.plot, time=meas.time, names=finger.coordinate_names)
    print(cal.summary())
    print(f"wrote {args.out}")
    return 0
