"""The fused compiled ``"paper"`` estimate against a plain NumPy closed form, one run.

Rows, on the bundled SoftHand finger (random postures inside the joint limits, random
tendon forces, gravity on):

* ``closed form``: ``softhand.closed_form_jacobian`` (eq. 22-23, vectorised NumPy) plus
  the ligament torque: the baseline (one core);
* ``estimate, numpy``: ``ContactEstimator(..., kernel="numpy").estimate(q, f, g)``;
* ``estimate, fused, k threads``: the same estimate with the compiled kernel
  (``kernel="numba"``, :mod:`handmodel.estimation.fused`) on ``k`` numba threads:
  contact map, gravity, ligament, condition numbers, limits, stops, solve, flags (the
  contact frames and the fields that follow from the others are built when read).

Rows at the stops: the finger open on its lower limits (every coordinate on its lower
limit, tendon force uniform in [0, 2] N), where the balance gains the stop reactions as
unknowns: the fused estimate solving them in the kernel, against the NumPy path (its
least squares and linear programmes, what the fused estimate redid before) on
``--stop-samples`` samples; and one-sample :class:`CompiledStream` steps, compiled
against the same step followed by the NumPy redo (p50 and p99 wall time).

A profile of the one-thread fused estimate follows: input validation, the kernel call
alone (outputs preallocated), the rest (allocation, the NumPy redo of the samples at a
joint stop, packaging into the ``Estimate``); then the kernel stage by stage (its loop
compiled with only its first stages, ``benchmarks/_kernel_stages.py``; skip with
``--no-stages``), and, for scale, a plain copy of the inputs (the memory traffic floor).

Times are the best of ``--repeat`` runs: CPU time of this process for the one-thread
rows (what one core does, whatever the machine's load) and wall time for every row
(the only measure of thread scaling); BLAS held to one thread. Compare the ratios
within one run: absolute rates move with the machine's load, printed in the header.

Rerun: ``.venv/bin/python benchmarks/bench_fused.py [--samples 1000000] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from _timing import best  # noqa: E402

import handmodel as hm  # noqa: E402
from handmodel.designs import softhand  # noqa: E402

G = np.array([0.0, 0.0, -9.81])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=1_000_000, help="batch size N")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument(
        "--stop-samples", type=int, default=200, help="samples and steps of numpy-redo rows"
    )
    parser.add_argument("--no-stages", action="store_true", help="skip the stage profile")
    args = parser.parse_args(argv)
    import numba

    P = softhand.DEFAULTS
    finger = hm.Finger.from_urdf(softhand.BUNDLED_URDF)
    lig = P.ligament()
    rng = np.random.default_rng(0)
    N = args.samples
    h = rng.uniform(finger.lower, finger.upper, size=(N, finger.n))
    f = rng.uniform(1.0, 10.0, N)
    slow = hm.ContactEstimator(finger, lig, P.r, kernel="numpy")
    fast = hm.ContactEstimator(finger, lig, P.r, kernel="numba")
    a, b = slow.estimate(h[:1000], f[:1000], G), fast.estimate(h[:1000], f[:1000], G)
    agree = float(np.abs(a.forces - b.forces).max())

    rows = []
    rows.append(
        (
            "closed form (eq. 22-23 + E)",
            1,
            *best(lambda: (softhand.closed_form_jacobian(2 * h), lig.torque(h)), args.repeat),
        )
    )
    rows.append(("estimate, numpy path", 1, *best(lambda: slow.estimate(h, f, G), args.repeat)))
    threads = numba.config.NUMBA_NUM_THREADS
    for k in sorted({1, 2, threads}):
        if k > threads:
            continue
        numba.set_num_threads(k)
        label = f"estimate, fused, {k} thread{'s' if k > 1 else ''}"
        rows.append((label, k, *best(lambda: fast.estimate(h, f, G), args.repeat)))
    numba.set_num_threads(1)
    from handmodel.estimation import fused as fused_mod

    group = fast._fused
    pk = group.packed(G)
    out = fused_mod.allocate(N, pk)
    qc, fc = np.ascontiguousarray(h), np.ascontiguousarray(f)
    kernel_only = best(lambda: group.run(qc, fc, G, pk, out), args.repeat)[0]
    profile = [
        ("input validation", best(lambda: fast._inputs(h, f, G), args.repeat)[0]),
        ("kernel call, outputs preallocated", kernel_only),
    ]
    stages = []
    if not args.no_stages:
        from _kernel_stages import stage_times

        stages = stage_times(group, qc, fc, G, args.repeat)
    copy_in = best(lambda: (qc.copy(), fc.copy()), args.repeat)[0]
    # the open finger on its lower stops
    from handmodel.estimation.compiled_stream import CompiledStream

    Ns, Nb = min(N, 100_000), min(args.stop_samples, N)
    hs = np.tile(finger.lower, (Ns, 1))
    fs = rng.uniform(0.0, 2.0, Ns)
    stop_rows = [
        ("at stops, fused", Ns, best(lambda: fast.estimate(hs, fs, G), args.repeat)[0]),
        ("at stops, numpy path", Nb, best(lambda: slow.estimate(hs[:Nb], fs[:Nb], G), 1)[0]),
    ]
    ref = slow.estimate(hs[:Nb], fs[:Nb], G)
    got = fast.estimate(hs[:Nb], fs[:Nb], G)
    stop_agree = max(
        float(np.abs(getattr(got, k) - getattr(ref, k)).max()) for k in ("forces", "reaction")
    )
    stream = CompiledStream(fast)

    def redo_step(qi, fi):
        stream.step(qi, fi, G)
        stream._flag[:] = 1  # at a stop: redone by the NumPy path, as before
        stream._redo(G)

    def wall_steps(step, count):
        for i in range(min(100, count)):
            step(hs[i], fs[i])
        t = np.empty(count)
        for i in range(count):
            w = time.perf_counter_ns()
            step(hs[i], fs[i])
            t[i] = time.perf_counter_ns() - w
        return np.percentile(t, [50, 99]) * 1e-3

    step_rows = [
        ("at stops, CompiledStream.step", wall_steps(lambda a, b: stream.step(a, b, G), 20_000)),
        ("at stops, step + numpy redo", wall_steps(redo_step, Nb)),
    ]
    numba.set_num_threads(threads)

    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(
        f"fused paper estimate, bundled SoftHand finger (n = m = {finger.n}), N = {N}; "
        f"numpy {np.__version__}, numba {numba.__version__}"
    )
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; "
        f"best of {args.repeat}; fused and numpy forces agree to {agree:.1e} N"
    )
    ref_cpu, ref_wall = rows[0][2], rows[0][3]
    print()
    head = f"{'path':32s} {'CPU s':>7s} {'wall s':>7s} {'samples/s (wall)':>17s}"
    print(f"{head} {'CPU / closed form':>18s} {'wall / closed form':>19s}")
    for label, k, cpu, wall in rows:
        cpu_ratio = f"{cpu / ref_cpu:18.3f}" if k == 1 else f"{'(threads)':>18s}"
        print(
            f"{label:32s} {cpu:7.3f} {wall:7.3f} {N / wall:17.4g} {cpu_ratio} "
            f"{wall / ref_wall:19.3f}"
        )
    print()
    head = f"{'at the joint stops, 1 thread':32s} {'samples':>7s} {'CPU s':>7s}"
    print(f"{head} {'samples/s (CPU)':>16s}")
    for label, n_s, cpu in stop_rows:
        print(f"{label:32s} {n_s:7d} {cpu:7.3f} {n_s / cpu:16.4g}")
    ratio = (stop_rows[1][2] / stop_rows[1][1]) / (stop_rows[0][2] / stop_rows[0][1])
    print(f"  fused {ratio:.3g}x the numpy path's rate at the stops; agree to {stop_agree:.1e}")
    for label, (p50, p99) in step_rows:
        print(f"  {label:40s} p50 {p50:9.1f} us  p99 {p99:9.1f} us (wall)")
    one = next(r for r in rows if r[0].startswith("estimate, fused, 1"))
    print()
    print(f"profile of the one-thread fused estimate ({one[2]:.3f} s CPU):")
    rest = one[2] - sum(t for _, t in profile)
    for label, t in [*profile, ("the rest: allocation, stop samples, packaging", rest)]:
        print(f"  {label:48s} {t:7.3f} s  {100 * t / one[2]:5.1f} %")
    if stages:
        print()
        print("the kernel by stage, 1 thread, outputs preallocated (ns per sample, CPU):")
        prev = 0.0
        for label, t in stages:
            print(f"  {label:48s} {1e9 * t / N:7.1f} total {1e9 * (t - prev) / N:7.1f} stage")
            prev = t
    print(f"  {'for scale: a copy of the inputs q, f':48s} {1e9 * copy_in / N:7.1f}")
    print(f"  {'for scale: the closed form':48s} {1e9 * ref_cpu / N:7.1f}")
    print()
    print("goals:")
    print(f"  fused estimate, one core: CPU time / closed form <= 1.0: {one[2] / ref_cpu:.2f}")
    print(f"  fused estimate >= 5e6 samples/s on one core (CPU): {N / one[2]:.3g}")
    for label, _k, _cpu, wall in rows[3:]:
        print(
            f"  {label}: {one[3] / wall:.2f}x the one-thread wall rate, wall / closed form "
            f"{wall / ref_wall:.2f}, {N / wall:.3g} samples/s (wall)"
        )
    print()
    print(
        f"rerun: .venv/bin/python benchmarks/bench_fused.py --samples {N} --repeat {args.repeat} "
        f"--stop-samples {Nb}{' --no-stages' if args.no_stages else ''}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
