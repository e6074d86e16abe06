"""``handmodel estimate --chunk-size N``: a long log in bounded memory.

The log is read ``N`` samples at a time (:class:`~handmodel.sensing.chunks.LogChunks`),
each chunk goes through the same chain as the whole-log path (encoder angles to
coordinates, tendon force, gravity, the estimate of every finger) and its rows are
appended to the forces file as they come
(:func:`~handmodel.sensing.chunks.write_table_chunks`: a temporary file renamed at the
end, never a partial file). Every step is per sample, so the file equals the one the
whole-log path writes. IMU logs are filtered over the whole log (VQF is acausal) and
are refused here.
"""

from __future__ import annotations

import contextlib
import itertools
import sys
from pathlib import Path

from ..exceptions import LogFormatError, ModelFileError, ParameterError
from ._common import bar, method_options
from ._target import estimate, load_target
from ._target import measure as measure_chunk


def run_chunked(args, meta_of) -> int:
    """Estimate ``args.log`` chunk by chunk and write ``args.out``; the exit code.

    Args:
        args: The parsed ``estimate`` arguments (``chunk_size`` set).
        meta_of: ``meta_of(args, target, log_meta, source)``: the forces file's metadata.
    """
    from ..sensing.chunks import LogChunks, shifted, write_table_chunks
    from .estimate import forces_table, report

    if getattr(args, "bag", None):
        raise ParameterError("--chunk-size reads a log file (--log), not a bag: drop one")
    if not args.log:
        raise ParameterError("give the log: --log FILE (CSV or NPZ)")
    target = getattr(args, "loaded_target", None)  # already loaded by the command
    if target is None:
        target = load_target(args.model, params=getattr(args, "params", None))
    if target.model is None:
        raise ModelFileError(
            f"--model {args.model}: give a model file (TOML), not a URDF: it holds the "
            "transmission, motor and elastic terms"
        )
    if target.model.elastic_params is None:
        raise ModelFileError(
            f"{args.model}: no [elastic] table; pass --params PARAMS.toml from "
            "'handmodel calibrate'"
        )
    chunks = LogChunks(args.log, args.chunk_size)
    if not any(name.startswith("theta") for name in chunks.names):
        raise ParameterError(
            f"--chunk-size needs encoder angles (theta{{j}} columns) in {args.log}; an IMU "
            "log is filtered over the whole log: drop --chunk-size"
        )
    estimators = target.estimators(args.method, **method_options(args))
    model = target.model
    motor = None if "force" in chunks.names else model.motor()
    state = {"n": 0, "bad": 0, "loose": 0}

    def blocks():
        for log in chunks:
            log.check_phalanges(target.m, f"{args.model} has {target.m} phalanges")
            try:
                meas = measure_chunk(target, log, args.filter, model.gravity, motor)
            except LogFormatError as e:  # its row counted from the start of the file
                raise shifted(e, state["n"]) from None
            res = estimate(target, estimators, meas.q, meas.f, meas.g)
            header, rows = forces_table(target, meas, res)
            state["n"] += len(rows)
            state["bad"] += int((~res.valid).sum())
            state["loose"] += int((res.valid & ~res.consistent).sum())
            yield header, rows

    npz = Path(args.out).suffix.lower() == ".npz"
    rows = chunks.n_samples if npz else None
    meta = meta_of(args, target, chunks.meta, "encoders", estimators)
    # a progress bar on a terminal (its total: an NPZ's header, a pass over a CSV's lines)
    shown = sys.stderr.isatty()
    with bar(chunks.n_samples, "estimating") if shown else contextlib.nullcontext() as b:
        it = _advancing(blocks(), b)
        header, first = next(it)  # the header comes with the first block's rows
        data = itertools.chain([first], (block for _, block in it))
        write_table_chunks(args.out, header, data, meta, rows=rows)
    report(state["n"], state["bad"], state["loose"], args.out)
    return 0


def _advancing(blocks, b):
    """``blocks`` (header, rows) pairs, advancing the progress bar ``b`` (or ``None``)."""
    for header, rows in blocks:
        if b is not None:
            b.update(len(rows))
        yield header, rows
