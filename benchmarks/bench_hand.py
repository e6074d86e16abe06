"""Whole-hand ``paper`` estimate: one compiled call over every finger, batch and stream.

The bundled five-finger SoftHand (``handmodel.designs.softhand_hand``, its model file's
ligaments and moment arms), random postures inside the joint limits, random tendon
forces, gravity on.

Batch rows (``--samples`` hand samples):

* ``per finger, numpy``: each finger's ``ContactEstimator(kernel="numpy")`` on its
  columns (the reference path);
* ``per finger, compiled``: each finger's compiled estimate, a Python loop over fingers;
* ``hand, one compiled call, k threads``: ``HandEstimator.estimate`` (every finger in one
  call of the kernel, :class:`~handmodel.estimation.fused.FusedGroup`) on ``k`` numba
  threads.

Stream rows (``--steps`` one-sample steps after ``--warmup`` steps): the latency of one
whole-hand step, p50 and p99, wall time (what a control loop sees, including the
machine's scheduling) and CPU time of the thread (what the step costs):

* ``StreamingEstimator x 5``: the Python-float streaming estimator of each finger;
* ``CompiledStream.step``: :class:`~handmodel.estimation.compiled_stream.CompiledStream`
  over the hand, one compiled call per step, preallocated buffers; again with Python's
  garbage collector frozen and disabled while timing (``gc.freeze()``, as a control
  loop would after its set-up: a collection otherwise lands in a step now and then).

Rows at the stops: the open hand, every coordinate on its lower limit and a small tendon
force (uniform in [0, 2] N), where each finger's balance gains its stop reactions as
unknowns (:mod:`handmodel.estimation.stops`). ``compiled`` rows solve them in the
kernel, the force bounds from the previous sample's bases checked by the optimality
conditions (``warm starts``, the default) or by enumerating every basis at every
sample (``enumeration``: the path before the warm starts, ``warm_stops=False``);
``numpy redo`` rows time what the kernel did before it solved stops: the same compiled
call, then each finger at a stop redone by its NumPy path (least squares and linear
programmes), on ``--stop-samples`` samples and steps. The at-stops goal lines give the
warm stream step's p50 and p99, wall and CPU, against the 50 us goal.

Times of batch rows are the best of ``--repeat`` runs (CPU time for one-thread rows, wall
time for all; BLAS held to one thread). Absolute rates move with the machine's load,
printed in the header: compare rows within one run.

Rerun: ``.venv/bin/python benchmarks/bench_hand.py [--samples 200000] [--steps 20000]``
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from _timing import best  # noqa: E402

import handmodel as hm  # noqa: E402
from handmodel import modelfile  # noqa: E402
from handmodel.designs import softhand_hand  # noqa: E402
from handmodel.estimation.compiled_stream import CompiledStream  # noqa: E402

G = np.array([0.0, 0.0, -9.81])


def latencies(step, q, f, warmup: int, frozen: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Wall and thread-CPU time [s] of each ``step(q[i], f[i], G)`` after ``warmup``
    (``frozen``: Python's garbage collector frozen and off while timing)."""
    for i in range(min(warmup, len(q))):
        step(q[i], f[i], G)
    if frozen:
        gc.collect()
        gc.freeze()
        gc.disable()
    wall = np.empty(len(q))
    cpu = np.empty(len(q))
    pc, tt = time.perf_counter_ns, time.thread_time_ns
    for i in range(len(q)):
        c, w = tt(), pc()
        step(q[i], f[i], G)
        wall[i] = pc() - w
        cpu[i] = tt() - c
    if frozen:
        gc.enable()
        gc.unfreeze()
    return wall * 1e-9, cpu * 1e-9


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=200_000, help="batch hand samples")
    parser.add_argument("--steps", type=int, default=20_000, help="timed stream steps")
    parser.add_argument("--warmup", type=int, default=1_000, help="stream steps not timed")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--stop-samples", type=int, default=200, help="samples and steps of numpy-redo rows"
    )
    args = parser.parse_args(argv)
    import numba

    he = modelfile.load(softhand_hand.BUNDLED_MODEL).hand_estimator()
    hand = he.hand
    rng = np.random.default_rng(0)
    lo = np.concatenate([fi.lower for fi in hand.fingers.values()])
    hi = np.concatenate([fi.upper for fi in hand.fingers.values()])
    N = args.samples
    q = rng.uniform(lo, hi, (N, hand.n))
    f = rng.uniform(1.0, 10.0, N)
    slow = {
        k: hm.ContactEstimator(e.finger, e.elastic, e.transmission, kernel="numpy")
        for k, e in he.estimators.items()
    }

    def per_finger(ests):
        return [ests[k].estimate(q[:, s], f, G) for k, s in hand.slices.items()]

    check = he.estimate(q[:2000], f[:2000], G)
    agree = max(
        float(np.abs(check[k].forces - slow[k].estimate(q[:2000, s], f[:2000], G).forces).max())
        for k, s in hand.slices.items()
    )
    rows = [
        ("per finger, numpy", 1, *best(lambda: per_finger(slow), 1)),
        ("per finger, compiled", 1, *best(lambda: per_finger(he.estimators), args.repeat)),
    ]
    threads = numba.config.NUMBA_NUM_THREADS
    for k in sorted({1, 2, threads}):
        if k > threads:
            continue
        numba.set_num_threads(k)
        label = f"hand, one compiled call, {k} thread{'s' if k > 1 else ''}"
        rows.append((label, k, *best(lambda: he.estimate(q, f, G), args.repeat)))
    numba.set_num_threads(threads)

    S = args.steps
    qs, fs = q[:S], f[:S]
    streams = [hm.StreamingEstimator(he.estimators[k]) for k in hand.fingers]
    cols = [hand.slices[k] for k in hand.fingers]

    def python_step(qi, fi, g):
        for st, c in zip(streams, cols):
            st.update(qi[c], fi, g)

    compiled = CompiledStream(he)
    stream_rows = [
        ("StreamingEstimator x 5", *latencies(python_step, qs, fs, args.warmup)),
        ("CompiledStream.step", *latencies(compiled.step, qs, fs, args.warmup)),
        ("CompiledStream.step, gc frozen", *latencies(compiled.step, qs, fs, 0, True)),
    ]

    # the open hand on its lower stops: compiled stop solves against the NumPy redo
    qa = np.tile(lo, (N, 1))
    fa = rng.uniform(0.0, 2.0, N)
    Nb = min(args.stop_samples, N)

    def redo_batch():
        he.estimate(qa[:Nb], fa[:Nb], G)
        for k, s in hand.slices.items():
            e = he.estimators[k]
            e.solve(e.build(qa[:Nb, s], fa[:Nb], G))

    group = he.fused_group()

    def enumerated_batch():
        group.warm_stops = False
        try:
            return he.estimate(qa, fa, G)
        finally:
            group.warm_stops = True

    numba.set_num_threads(1)
    stop_rows = [
        ("at stops, compiled, warm starts", N, *best(lambda: he.estimate(qa, fa, G), args.repeat)),
        ("at stops, compiled, enumeration", N, *best(enumerated_batch, args.repeat)),
        ("at stops, numpy redo", Nb, *best(redo_batch, 1)),
    ]
    numba.set_num_threads(threads)
    warm_batch, enum_batch = he.estimate(qa, fa, G), enumerated_batch()
    warm_agree = max(
        float(
            np.nanmax(
                np.abs(np.asarray(getattr(warm_batch[k], fld)) - getattr(enum_batch[k], fld))
            )
        )
        for k in hand.fingers
        for fld in ("forces", "reaction")
    )
    check = he.estimate(qa[:Nb], fa[:Nb], G)
    stop_agree = max(
        float(np.nanmax(np.abs(np.asarray(getattr(check[k], fld)) - getattr(ref, fld))))
        for k, s in hand.slices.items()
        for ref in [slow[k].estimate(qa[:Nb, s], fa[:Nb], G)]
        for fld in ("forces", "reaction")
    )
    at_stop = compiled_at = CompiledStream(he)
    enumerating = CompiledStream(he, warm_stops=False)

    def redo_step(qi, fi, g):
        at_stop.step(qi, fi, g)
        at_stop._flag[:] = 1  # every finger of the open hand is at a stop: redo it
        at_stop._redo(g)

    stream_rows += [
        ("at stops, CompiledStream.step", *latencies(compiled_at.step, qa[:S], fa[:S], 0, True)),
        ("at stops, step, enumeration", *latencies(enumerating.step, qa[:S], fa[:S], 0, True)),
        ("at stops, step + numpy redo", *latencies(redo_step, qa[:Nb], fa[:Nb], 0, True)),
    ]

    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(
        f"whole-hand paper estimate, bundled SoftHand hand ({len(hand.fingers)} fingers, "
        f"{hand.n} coordinates), N = {N}; numpy {np.__version__}, numba {numba.__version__}"
    )
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; "
        f"best of {args.repeat}; hand call and numpy forces agree to {agree:.1e} N"
    )
    print()
    ref_cpu = rows[0][2]
    head = f"{'batch path':36s} {'CPU s':>7s} {'wall s':>7s}"
    print(f"{head} {'hand-samples/s (CPU)':>21s} {'(wall)':>10s} {'CPU / numpy':>12s}")
    for label, k, cpu, wall in rows:
        rate_cpu = f"{N / cpu:21.4g}" if k == 1 else f"{'(threads)':>21s}"
        ratio = f"{cpu / ref_cpu:12.3f}" if k == 1 else f"{'':>12s}"
        print(f"{label:36s} {cpu:7.3f} {wall:7.3f} {rate_cpu} {N / wall:10.4g} {ratio}")
    print()
    head = f"{'batch at the stops, 1 thread':36s} {'samples':>7s} {'CPU s':>7s}"
    print(f"{head} {'hand-samples/s (CPU)':>21s}")
    for label, n_s, cpu, _wall in stop_rows:
        print(f"{label:36s} {n_s:7d} {cpu:7.3f} {n_s / cpu:21.4g}")
    speedup = (stop_rows[2][2] / stop_rows[2][1]) / (stop_rows[0][2] / stop_rows[0][1])
    print(f"  compiled stops {speedup:.3g}x the numpy redo's rate; agree to {stop_agree:.1e}")
    print(
        f"  warm starts {stop_rows[1][2] / stop_rows[0][2]:.3g}x the enumeration's rate; "
        f"forces and reactions agree to {warm_agree:.1e}"
    )
    print()
    cols_head = "".join(f"{c:>10s}" for c in ("p50 wall", "p99 wall", "p50 CPU", "p99 CPU"))
    print(f"{'stream, one hand step':36s}{cols_head}")
    for label, wall, cpu in stream_rows:
        w50, w99 = np.percentile(wall, [50, 99]) * 1e6
        c50, c99 = np.percentile(cpu, [50, 99]) * 1e6
        print(f"{label:36s} {w50:7.1f} us {w99:7.1f} us {c50:7.1f} us {c99:7.1f} us")
    one = next(r for r in rows if r[0].startswith("hand, one compiled call, 1"))
    best_wall = min(r[3] for r in rows if r[0].startswith("hand, one"))
    w99, c99 = (np.percentile(x, 99) * 1e6 for x in stream_rows[2][1:])
    (sw50, sw99), (sc50, sc99) = (np.percentile(x, [50, 99]) * 1e6 for x in stream_rows[3][1:])
    print()
    print("goals:")
    print(f"  hand batch >= 1e6 hand-samples/s, one core (CPU): {N / one[2]:.3g}")
    print(f"  hand batch >= 1e6 hand-samples/s, best wall rate: {N / best_wall:.3g}")
    print(f"  stream step (gc frozen) <= 50 us at p99, wall: {w99:.1f} us")
    print(f"  stream step (gc frozen) <= 50 us at p99, CPU: {c99:.1f} us")
    print(
        f"  at stops, stream step (gc frozen) <= 50 us at p99, wall: {sw99:.1f} us "
        f"(p50 {sw50:.1f} us) {'met' if sw99 <= 50 else 'NOT met'}"
    )
    print(
        f"  at stops, stream step (gc frozen) <= 50 us at p99, CPU: {sc99:.1f} us "
        f"(p50 {sc50:.1f} us) {'met' if sc99 <= 50 else 'NOT met'}"
    )
    print()
    print(
        f"rerun: .venv/bin/python benchmarks/bench_hand.py --samples {N} --steps {S} "
        f"--repeat {args.repeat} --stop-samples {Nb}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
