"""Loading and progress helpers shared by the ``calibrate`` and ``estimate`` commands."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

from .._optional import progress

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
    log = read_log(args.log)
    return model, finger, log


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
