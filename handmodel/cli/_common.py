"""Loading and progress helpers shared by the ``calibrate`` and ``estimate`` commands
(finger or hand: :mod:`handmodel.cli._target`)."""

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
    """``(target, log)`` from ``--model`` (a finger or a hand), ``--params`` and ``--log``."""
    from ..sensing.logs import read_log
    from ._target import load_target

    target = load_target(args.model, params=getattr(args, "params", None))
    if target.model is None:
        from ..exceptions import ModelFileError

        raise ModelFileError(
            f"--model {args.model}: give a model file (TOML), not a URDF: it holds the "
            "transmission, motor and elastic terms"
        )
    return target, read_log(args.log)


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
