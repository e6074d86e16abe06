"""Samples per second on the bundled SoftHand finger: the per-sample Pinocchio loop, the
compiled planar batch path, the paper's hand-derived closed form, and the streaming
estimator's latency, all in one run.

Rows (random postures inside the joint limits, random tendon forces, gravity on):

* ``pinocchio loop``: ``Finger.reduced_jacobian(q, backend="pinocchio")`` (one
  Pinocchio call per sample) plus the ligament torque;
* ``closed form``: ``softhand.closed_form_jacobian`` (eq. 22-23, vectorised NumPy) plus
  the ligament torque: the reference the batch path is compared with;
* ``batch J_r^T``: ``Finger.reduced_jacobian(q)`` (compiled planar path) plus the
  ligament torque: the same work as the closed form, for any planar URDF;
* ``batch gravity``: ``Finger.gravity(q, g)``;
* ``batch estimate``: ``ContactEstimator(..., kernel="numpy").estimate(q, f, g)``:
  contact map, frames, gravity, ligament, condition numbers, limits, solve and checks,
  on the NumPy path (``benchmarks/bench_fused.py`` times the compiled kernel);
* ``pinocchio estimate``: the same estimate through the per-sample Pinocchio path;
* ``streaming``: ``StreamingEstimator.update(q, f, g)``, per-sample latency.

Rates use this process's CPU time (best of ``--repeat`` runs), BLAS held to one
thread: compare the ratios within one run; absolute numbers move with the machine's
load, which the header prints.

Rerun: ``.venv/bin/python benchmarks/bench_speed.py [--samples 1000000] [--loop 2000]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

# one core: no BLAS threads (set before numpy loads its BLAS)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

import handmodel as hm  # noqa: E402
from handmodel.designs import softhand  # noqa: E402
from handmodel.estimation.streaming import StreamingEstimator  # noqa: E402

G = np.array([0.0, 0.0, -9.81])


def best_cpu(fn, repeat: int) -> float:
    """Smallest CPU time [s] of ``repeat`` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=1_000_000, help="batch size N")
    parser.add_argument("--loop", type=int, default=2000, help="samples for Pinocchio loops")
    parser.add_argument("--stream", type=int, default=20000, help="streaming updates")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    P = softhand.DEFAULTS
    finger = hm.Finger.from_urdf(softhand.BUNDLED_URDF)
    slow = hm.Finger.from_urdf(softhand.BUNDLED_URDF, backend="pinocchio")
    # the same finger, per-sample Pinocchio path only
    lig = P.ligament()
    rng = np.random.default_rng(0)
    N, Nl = args.samples, args.loop
    h = rng.uniform(finger.lower, finger.upper, size=(N, finger.n))
    f = rng.uniform(1.0, 10.0, N)
    est = hm.ContactEstimator(finger, lig, P.r, kernel="numpy")
    est_slow = hm.ContactEstimator(slow, lig, P.r)

    rows = []

    def row(label, samples, seconds):
        rows.append((label, samples, seconds, samples / seconds))

    row(
        "pinocchio loop (J_r^T + E)",
        Nl,
        best_cpu(
            lambda: (finger.reduced_jacobian(h[:Nl], backend="pinocchio"), lig.torque(h[:Nl])),
            1,
        ),
    )
    row(
        "closed form (eq. 22-23 + E)",
        N,
        best_cpu(lambda: (softhand.closed_form_jacobian(2 * h), lig.torque(h)), args.repeat),
    )
    row(
        "batch J_r^T + E (compiled)",
        N,
        best_cpu(lambda: (finger.reduced_jacobian(h), lig.torque(h)), args.repeat),
    )
    row("batch gravity G(q)", N, best_cpu(lambda: finger.gravity(h, G), args.repeat))
    row("batch estimate (paper)", N, best_cpu(lambda: est.estimate(h, f, G), args.repeat))
    row(
        "pinocchio estimate (paper)", Nl, best_cpu(lambda: est_slow.estimate(h[:Nl], f[:Nl], G), 1)
    )

    # streaming: per-update latency, wall clock per call
    stream = StreamingEstimator(est)
    Ns = min(args.stream, N)
    qs = list(h[:Ns])
    fs = f[:Ns].tolist()
    for s in range(min(1000, Ns)):  # warm-up
        stream.update(qs[s], fs[s], G)
    lat = np.empty(Ns)
    clock = time.perf_counter
    for s in range(Ns):
        t = clock()
        stream.update(qs[s], fs[s], G)
        lat[s] = clock() - t
    t = time.process_time()
    for s in range(Ns):
        stream.update(qs[s], fs[s], G)
    stream_cpu = time.process_time() - t
    row("streaming update (one sample)", Ns, stream_cpu)

    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"handmodel speed, bundled SoftHand finger (n = m = {finger.n}); numpy {np.__version__}")
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; "
        "rates per CPU second, BLAS on one thread, best of "
        f"{args.repeat} for the batch rows"
    )
    ref = rows[1][3]
    print()
    print(f"{'path':34s} {'samples':>9s} {'CPU s':>8s} {'samples/s':>12s} {'/closed form':>13s}")
    for label, samples, seconds, rate in rows:
        print(f"{label:34s} {samples:9d} {seconds:8.3f} {rate:12.4g} {rate / ref:13.3f}")
    print()
    print(
        f"streaming latency per update: mean {lat.mean() * 1e6:.1f} us, median "
        f"{np.median(lat) * 1e6:.1f} us, 99th percentile {np.percentile(lat, 99) * 1e6:.1f} us"
    )
    batch = rows[2][3]
    print()
    print("goals:")
    print(f"  batch J_r^T + E time / closed form time <= 1.5: {ref / batch:.2f}")
    print(f"  batch estimate >= 1e6 samples/s: {rows[4][3]:.3g}")
    print(f"  batch estimate vs pinocchio estimate: {rows[4][3] / rows[5][3]:.0f}x")
    print(f"  streaming <= 20 us per sample: median {np.median(lat) * 1e6:.1f} us")
    print()
    print(
        "rerun: .venv/bin/python benchmarks/bench_speed.py "
        + " ".join(f"--{k} {v}" for k, v in vars(args).items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
