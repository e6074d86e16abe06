"""Loading and progress helpers shared by the ``calibrate`` and ``estimate`` commands
(finger or hand: :mod:`handmodel.cli._target`)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

from .._optional import progress
from ..exceptions import ModelFileError, ParameterError

#: Samples per estimation block (progress granularity, memory).
BLOCK = 20000


@contextlib.contextmanager
def bar(total: int, desc: str) -> Iterator[Any]:
    """A progress bar over ``total`` samples on a terminal (tqdm installed), else ``None``.

    The bar is advanced by hand (``bar.update(n)``); it is closed on exit.
    """
    enabled = None if sys.stderr.isatty() else False
    # a tqdm bar (untyped), or the range itself without one
    it: Any = progress(range(total), enabled, total=total, desc=desc, unit="sample")
    if not hasattr(it, "update"):
        yield None
        return
    try:
        yield it
    finally:
        it.close()


#: The command-line flag of each method option the CLI takes, and its argument.
OPTION_FLAGS = {"friction": ("--friction", "MU")}


def method_options(args) -> dict[str, Any]:
    """The method options of ``--method`` from their flags (``--friction``), checked
    with the flags' names: a required option without its flag, or a value the method
    refuses, is reported as ``--friction``, not as the library's ``friction=``.

    Raises:
        ParameterError: A required option's flag is missing, or its value is refused.
    """
    from ..estimation.methods import get_method

    entry = get_method(args.method)
    options: dict[str, Any] = {}
    for name, (flag, metavar) in OPTION_FLAGS.items():
        value = getattr(args, name, None)
        opt = entry.option(name)
        if opt is None:  # another method's option: validated and unused, as in Python
            if value is not None:
                options[name] = value
            continue
        if value is None:
            if opt.required:
                raise ParameterError(
                    f"--method {args.method} needs {flag} {metavar} ({opt.summary}), "
                    f"e.g. {flag} 0.5"
                )
            continue
        try:
            options[name] = opt.value(value)
        except ParameterError as e:
            said = str(e).removeprefix(f"{name} ")  # "friction must be ..." -> "must be ..."
            raise ParameterError(f"{flag} {value}: {said}") from e
    return options


def load(args):
    """``(target, log)`` from ``--model`` (a finger or a hand), ``--params`` and ``--log``."""
    from ..sensing.logs import read_log
    from ._target import load_target

    target = getattr(args, "loaded_target", None)  # already loaded by the command
    if target is None:
        target = load_target(args.model, params=getattr(args, "params", None))
    if target.model is None:
        raise ModelFileError(
            f"--model {args.model}: give a model file (TOML), not a URDF: it holds the "
            "transmission, motor and elastic terms"
        )
    log = _bag_log(args, target) if getattr(args, "bag", None) else read_log(_log_path(args))
    return target, log


def _log_path(args) -> str:
    if getattr(args, "log", None) is None:
        raise ParameterError("give the log: --log FILE (CSV or NPZ), or --bag FILE")
    return args.log


def _bag_log(args, target):
    """The log of ``--bag`` with ``--joints`` and ``--current`` (a single finger)."""
    from ..sensing.ros import read_bag

    if getattr(args, "log", None):
        raise ParameterError("give --log or --bag, not both")
    missing = [f for f in ("joints", "current") if not getattr(args, f, None)]
    if missing:
        raise ParameterError(
            "--bag needs " + " and ".join(f"--{f}" for f in missing) + " (--joints TOPIC: "
            "the sensor_msgs/JointState topic; --current TOPIC/FIELD: the motor current [A])"
        )
    if target.hand is not None:
        raise ParameterError(
            f"--bag reads one finger's joint states, and {args.model} describes a hand; "
            "give a finger's model file, or convert the bag to a hand log (--log)"
        )
    finger = next(iter(target.fingers.values()))
    return read_bag(args.bag, finger, args.joints, args.current)


def measure(target, log, filt):
    """The log's :class:`~handmodel.sensing.chain.Measurements` (posture, tendon force),
    every finger's coordinates concatenated."""
    from ._target import measure as _measure

    model = target.model
    motor = model.motor() if log.force is None else None
    with bar(log.n_samples, "filtering") as b:
        callback = None if b is None else (lambda n: b.update(n - b.n))
        meas = _measure(target, log, filt, model.gravity, motor, progress=callback)
        if b is not None:
            b.update(log.n_samples - b.n)
    return meas
