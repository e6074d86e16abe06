"""Time per sample of every estimator, the relaxed ones included, on the same postures.

The bundled SoftHand finger at N random postures under one tendon force; each method
builds and solves the whole batch. Times are the median of a few runs within this one
process; compare the ratios, not the absolute values (the comparison of
``handmodel reproduce compare`` reports the same per family).

Then the relaxed estimators' two solvers (``solver="reference"``, SciPy, the baseline;
``"compiled"``, numba) on the same cases, the whole ``estimate`` call timed, in samples
per second of the process's CPU time with 1 numba thread (and of the wall clock with
2 threads, which another process's load slows down), on two kinds of
torques: those of the random postures (mostly explained by no simple contact model:
``located`` ends on its most relaxed one) and those of random midpoint loads
(``J_r^T lambda``, ``lambda >= 0``: H1*, H2* hold). Last, the per-sample step of
:class:`~handmodel.estimation.relaxed_stream.RelaxedStreamingEstimator`: median and
99th percentile, wall clock and the thread's CPU time (on a loaded machine the wall
clock's tail is the scheduler's).

    .venv/bin/python benchmarks/bench_relaxed.py [--samples 200] [--repeat 3]
        [--batch 20000] [--reference 300] [--stream 5000]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.uncertainty import Noise

METHODS = {
    "paper": {"method": "paper"},
    "nnls": {"method": "nnls"},
    "pinv": {"method": "pinv"},
    "friction_cone": {"method": "friction_cone", "friction": 0.5},
    "located": {"method": "located", "friction": 0.5},
    "located (contacts)": {"method": "located", "friction": 0.5, "criterion": "contacts"},
    "located, no friction": {"method": "located"},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--batch", type=int, default=20000)
    ap.add_argument("--reference", type=int, default=300)
    ap.add_argument("--stream", type=int, default=5000)
    args = ap.parse_args(argv)
    finger = softhand.finger()
    P = softhand.DEFAULTS
    q = np.random.default_rng(0).uniform(0.05, 0.7, (args.samples, finger.n))
    rows = []
    for label, kw in METHODS.items():
        est = hm.ContactEstimator(finger, P.ligament(), P.r, **kw)
        est.estimate(q[:20], 8.0, (0, 0, -9.81))  # compiled kernels loaded before timing
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            est.estimate(q, 8.0, (0, 0, -9.81))
            times.append(time.perf_counter() - t0)
        rows.append((label, 1e3 * float(np.median(times)) / args.samples))
    est = hm.ContactEstimator(finger, P.ligament(), P.r)
    t0 = time.perf_counter()
    est.estimate(q, 8.0, (0, 0, -9.81), noise=Noise(q=0.004, f=0.1, parameters={"k": 10.0}))
    rows.append(("paper + covariance (q, f, k)", 1e3 * (time.perf_counter() - t0) / args.samples))
    base = rows[0][1]
    print(f"{'method':32s} {'ms/sample':>10s} {'x paper':>9s}")
    for label, ms in rows:
        print(f"{label:32s} {ms:10.4f} {ms / base:9.1f}")
    solvers(finger, args)
    streaming(finger, args)
    print(
        f"\nrerun: .venv/bin/python benchmarks/bench_relaxed.py --samples {args.samples} "
        f"--batch {args.batch} --reference {args.reference} --stream {args.stream}"
    )
    return 0


RELAXED = {
    "friction_cone": {"method": "friction_cone", "friction": 0.5},
    "located": {"method": "located", "friction": 0.5},
    "located, no friction": {"method": "located"},
}


def _rate(est, q, tau, repeat: int = 2, clock=time.process_time) -> float:
    """Samples per second of ``est.solve(est.build(q, ...))`` with torques ``tau``
    (``clock``: the process's CPU time, or the wall clock)."""
    best = np.inf
    for _ in range(repeat):
        t0 = clock()
        problem = est.build(q, 8.0, (0, 0, -9.81))
        if tau is not None:
            problem = dataclasses.replace(problem, tau=tau)
        est.solve(problem)
        best = min(best, clock() - t0)
    return len(q) / best


def solvers(finger, args) -> None:
    import numba

    P = softhand.DEFAULTS
    rng = np.random.default_rng(1)
    q = rng.uniform(0.05, 0.7, (args.batch, finger.n))
    lam = rng.uniform(0.1, 1.0, (args.batch, finger.m)) * (rng.random((args.batch, 3)) < 0.6)
    loads = np.einsum("nij,nj->ni", finger.reduced_jacobian(q), lam)
    nr = args.reference
    print(
        f"\n{'relaxed method':22s} {'torques':16s} {'reference /s':>13s} "
        f"{'compiled 1 thr /s':>18s} {'2 thr wall /s':>14s} {'x ref (1 thr)':>14s}"
    )
    for label, kw in RELAXED.items():
        for kind, tau in (("random postures", None), ("midpoint loads", loads)):
            ref = hm.ContactEstimator(finger, P.ligament(), P.r, solver="reference", **kw)
            fast = hm.ContactEstimator(finger, P.ligament(), P.r, solver="compiled", **kw)
            sub = None if tau is None else tau[:nr]
            r_ref = _rate(ref, q[:nr], sub, repeat=1)
            _rate(fast, q[:100], None if tau is None else tau[:100], repeat=1)  # compile
            numba.set_num_threads(1)
            rates = [_rate(fast, q, tau)]
            numba.set_num_threads(2)
            rates.append(_rate(fast, q, tau, clock=time.perf_counter))
            print(
                f"{label:22s} {kind:16s} {r_ref:13.0f} {rates[0]:18.0f} {rates[1]:14.0f} "
                f"{rates[0] / r_ref:14.0f}"
            )
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def streaming(finger, args) -> None:
    from handmodel.estimation.relaxed_stream import RelaxedStreamingEstimator

    P = softhand.DEFAULTS
    q = np.random.default_rng(2).uniform(0.05, 0.7, (args.stream, finger.n))
    g = np.array([0.0, 0.0, -9.81])
    print(
        f"\n{'streaming step':22s} {'wall p50 [us]':>14s} {'wall p99':>9s} "
        f"{'cpu p50 [us]':>13s} {'cpu p99':>8s}"
    )
    for label, kw in RELAXED.items():
        stream = RelaxedStreamingEstimator(hm.ContactEstimator(finger, P.ligament(), P.r, **kw))
        for s in range(50):  # warm
            stream.update(q[s], 8.0, g)
        wall, cpu = np.empty(len(q)), np.empty(len(q))
        for s in range(len(q)):
            t0, c0 = time.perf_counter(), time.thread_time()
            stream.update(q[s], 8.0, g)
            wall[s], cpu[s] = time.perf_counter() - t0, time.thread_time() - c0
        w50, w99 = np.percentile(wall, [50, 99]) * 1e6
        c50, c99 = np.percentile(cpu, [50, 99]) * 1e6
        print(f"{label:22s} {w50:14.1f} {w99:9.1f} {c50:13.1f} {c99:8.1f}")


if __name__ == "__main__":
    sys.exit(main())
