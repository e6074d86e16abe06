"""Samples per second of ``method="auto"`` on the held-out SoftHand grasps, per solver.

For each solver of ``auto`` (``reference``: the NumPy path; ``compiled``: the numba
kernels of :mod:`handmodel.estimation.posterior_compiled`) and each prior (the shipped
one, and any other prior file, e.g. a previous one, to see what the number of
candidates costs), in one process:

* **batch**: ``estimate`` on every held-out sample (build + solve), after a warm-up
  call, best of ``--repeat`` runs: samples per second of wall time and of CPU time
  (the CPU rate is the one to compare on a shared machine);
* **stream**: one sample at a time, ``--stream`` samples in log order (compiled:
  :class:`~handmodel.estimation.auto_stream.AutoStreamingEstimator`; reference:
  ``estimate`` of one sample):
  the median and 99th percentile of one step's wall time, and the 99th percentile of
  its CPU time.

* **stages** (compiled, shipped prior, one thread): CPU time per sample of each stage
  of the posterior (:mod:`_auto_stages`: the problem and columns, the Gaussian
  evidence of every hypothesis, the orthant probabilities by number of forces, the
  draws, the point estimate);
* the **goal** line: the compiled batch's samples per CPU second against 20 000.

Compiled kernels run on ``--threads`` numba threads (default 1: one core).

    .venv/bin/python benchmarks/bench_auto_speed.py [--data out/dataset] [--prior FILE ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _timing import best
from bench_auto import held_out

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.prior import ContactPrior, bundled_prior

SOLVERS = ("reference", "compiled")
#: The goal of the compiled batch [samples per CPU second, one core].
GOAL = 20_000


def stream_times(step, s, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall and CPU time [s] of each of ``count`` one-sample steps, in log order."""
    wall, cpu = np.empty(count), np.empty(count)
    for i in range(count):
        j = i % s.size
        c, t = time.process_time(), time.perf_counter()
        step(s.q[j], s.f[j], s.g[j])
        wall[i], cpu[i] = time.perf_counter() - t, time.process_time() - c
    return wall, cpu


def stepper(est, solver: str):
    """One sample's step: the compiled stream (:class:`AutoStreamingEstimator`), or
    the reference's one-sample ``estimate``."""
    if solver == "compiled":
        from handmodel.estimation.auto_stream import AutoStreamingEstimator

        return AutoStreamingEstimator(est).update
    return est.estimate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--prior", type=Path, nargs="*", default=[], help="other prior files")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stream", type=int, default=1000, help="one-sample steps timed")
    ap.add_argument("--threads", type=int, default=1, help="numba threads")
    ap.add_argument("--solver", choices=SOLVERS, nargs="*", default=list(SOLVERS))
    args = ap.parse_args(argv)
    try:
        import numba

        numba.set_num_threads(args.threads)
    except ImportError:
        pass
    s = held_out(args.data, "softhand")  # generated there first if missing
    P = softhand.DEFAULTS
    priors = [("shipped", bundled_prior("softhand"))]
    priors += [(str(p), ContactPrior.load(p)) for p in args.prior]
    head = f"{'prior':24s} {'cands':>9s} {'solver':>10s} {'N':>6s}"
    cols = f"{'batch/s wall':>12s} {'batch/s CPU':>12s} {'p50 [ms]':>9s} {'p99 [ms]':>9s}"
    print(f"{head} {cols} {'p99 CPU [ms]':>12s}")
    rates = {}
    for label, prior in priors:
        for solver in args.solver:
            est = hm.ContactEstimator(
                s.finger(), P.ligament(), P.r, method="auto", prior=prior, solver=solver
            )
            est.estimate(s.q[:40], s.f[:40], s.g[:40])  # compile or load the kernels
            est.estimate(s.q[0], s.f[0], s.g[0])
            cpu, wall = best(lambda est=est: est.estimate(s.q, s.f, s.g), args.repeat)
            step = stepper(est, solver)
            step(s.q[0], s.f[0], s.g[0])
            steps, steps_cpu = stream_times(step, s, args.stream)
            p50, p99 = np.percentile(steps, [50, 99]) * 1e3
            c99 = np.percentile(steps_cpu, 99) * 1e3
            shape = f"{prior.locations.shape[1]}x{prior.ratios.shape[1]}"
            if prior.joint:
                shape += f"+{max(len(c.weights) for c in prior.joint)}j"
            rates[label, solver] = s.size / cpu
            print(
                f"{label:24s} {shape:>9s} {solver:>10s} {s.size:6d} {s.size / wall:12.0f} "
                f"{s.size / cpu:12.0f} {p50:9.3f} {p99:9.3f} {c99:12.3f}"
            )
    for label, _ in priors:
        if (label, "reference") in rates and (label, "compiled") in rates:
            ratio = rates[label, "compiled"] / rates[label, "reference"]
            print(f"{label}: compiled / reference (CPU): {ratio:.1f}x")
    if "compiled" in args.solver:
        from _auto_stages import stages

        est = hm.ContactEstimator(s.finger(), P.ligament(), P.r, method="auto", solver="compiled")
        print(
            "\nstages of the compiled posterior (shipped prior, one thread, "
            f"best of {args.repeat})"
        )
        print(f"{'stage':36s} {'CPU us/sample':>13s}  note")
        for name, us, note in stages(est, s.q, s.f, s.g, args.repeat):
            print(f"{name:36s} {us:13.1f}  {note}")
        rate = rates["shipped", "compiled"]
        verdict = "met" if rate >= GOAL else "not met"
        print(f"\ngoal: compiled batch >= {GOAL} samples per CPU second: {rate:.0f} ({verdict})")
    extra = ("--prior " + " ".join(str(p) for p in args.prior)) if args.prior else ""
    print(
        f"\nrerun: {sys.executable} benchmarks/bench_auto_speed.py --data {args.data} "
        f"--threads {args.threads} --stream {args.stream} {extra}".rstrip()
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
