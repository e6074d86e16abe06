"""Loading and progress helpers shared by the ``calibrate`` and ``estimate`` commands."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

from .._optional import progress
from ..exceptions import ParameterError

#: Samples per estimation block (progress granularity, memory).
BLOCK = 20000


@contextlib.contextmanager
def bar(total: int, desc: str) -> Iterator[Any]:
    """A progress bar over ``total`` samples on a terminal (tqdm installed), else ``None``.

    The bar is advanced by hand (``bar.update(n)``); it is closed on exit.
    """
    enabled = None if sys.stderr.isatty() else False
    it = progress(range(total), enabled, total=total, desc=desc, unit="sample")
    if not hasattr(it, "update"):
        yield None
        return
    try:
        yield it
    finally:
        it.close()


def load(args):
    """``(model, finger, log)`` from ``--model``, ``--params`` and ``--log``."""
    from .. import modelfile
    from ..sensing.logs import read_log

    model = modelfile.load(args.model)
    if getattr(args, "params", None):
        model = model.with_elastic(modelfile.load_params(args.params)["elastic"])
    finger = model.finger()
    log = _bag_log(args, finger) if getattr(args, "bag", None) else read_log(_log_path(args))
    return model, finger, log


def _log_path(args) -> str:
    if getattr(args, "log", None) is None:
        raise ParameterError("give the log: --log FILE (CSV or NPZ), or --bag FILE")
    return args.log


def _bag_log(args, finger):
    """The log of ``--bag`` with ``--joints`` and ``--current``."""
    from ..sensing.ros import read_bag

    if getattr(args, "log", None):
        raise ParameterError("give --log or --bag, not both")
    missing = [f for f in ("joints", "current") if not getattr(args, f, None)]
    if missing:
        raise ParameterError(
            "--bag needs " + " and ".join(f"--{f}" for f in missing) + " (--joints TOPIC: "
            "the sensor_msgs/JointState topic; --current TOPIC/FIELD: the motor current [A])"
        )
    return read_bag(args.bag, finger, args.joints, args.current)


def measure(model, finger, log, filt):
    """The log's :class:`~handmodel.sensing.chain.Measurements` (posture, tendon force)."""
    from ..sensing.chain import measurements

    motor = model.motor() if log.force is None else None
    with bar(log.n_samples, "filtering") as b:
        callback = None if b is None else (lambda n: b.update(n - b.n))
        meas = measurements(
            finger, log, motor=motor, g_base=model.gravity, filter=filt, progress=callback
        )
        if b is not None:
            b.update(log.n_samples - b.n)
    return meas
