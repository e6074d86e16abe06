"""Time per sample of every estimator, the relaxed ones included, on the same postures.

The bundled SoftHand finger at N random postures under one tendon force; each method
builds and solves the whole batch. Times are the median of a few runs within this one
process; compare the ratios, not the absolute values (the comparison of
``handmodel reproduce compare`` reports the same per family).

Then the relaxed estimators' two solvers (``solver="reference"``, SciPy, the baseline;
``"compiled"``, numba) on the same cases, in samples per second of the process's CPU
time with 1 numba thread: the solve alone (columns given) for the reference, and for
the compiled solver cold (every sample from scratch) and warm (each sample from the
previous sample's active sets); then the whole compiled ``estimate`` call (build,
columns, solve, warm), with 1 thread and with 2 (wall clock, which another process's
load slows down). Three kinds of torques: those of random postures (mostly explained
by no simple contact model: ``located`` ends on its most relaxed one), random midpoint
loads (``J_r^T lambda``, ``lambda >= 0``: H1*, H2* hold), both shuffled, and a log-like
stream (a smooth posture path whose contacts switch on and off every 40 samples).
Last, the per-sample step of
:class:`~handmodel.estimation.relaxed_stream.RelaxedStreamingEstimator`, cold and warm,
on random postures and on a smooth path: median and 99th percentile, wall clock and
the thread's CPU time (on a loaded machine the wall clock's tail is the scheduler's),
with the compiled call alone inside the warm step ("kernel") and the reference's
one-sample ``estimate`` in the same run.

    .venv/bin/python benchmarks/bench_relaxed.py [--samples 200] [--repeat 3]
        [--batch 20000] [--reference 300] [--stream 5000]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np
from _timing import best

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


def _log(finger, N: int, seed: int = 3):
    """A log-like stream: a smooth posture path, and the torques of contacts that switch
    on and off every 40 samples (forces varying smoothly at the paper's points)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, N)[:, None]
    phase = rng.uniform(0, 2 * np.pi, finger.n)
    q = 0.35 + 0.3 * np.sin(2 * np.pi * (1.5 * t + phase / 7)) + 0.05 * np.sin(9 * t + phase)
    on = np.repeat(rng.random((N // 40 + 1, finger.m)) < 0.6, 40, axis=0)[:N]
    lam = on * (0.5 + 0.4 * np.sin(5 * t + phase[: finger.m]))
    return q, np.einsum("nij,nj->ni", finger.reduced_jacobian(q), lam)


def _solve_rate(est, cols, tau, solver: str, warm: bool, repeat: int) -> float:
    """Samples per second of the process's CPU time of the solve alone (columns given)."""
    from handmodel.estimation.friction import solve_friction_cone
    from handmodel.estimation.located import solve_located

    o = est.options
    mu = float(o["friction"] or 0.0)
    scale = 8.0 * np.linalg.norm(est.transmission.r)
    if est.method == "friction_cone":

        def fn():
            solve_friction_cone(cols, tau, mu, solver=solver, warm=warm)
    else:

        def fn():
            solve_located(
                cols, tau, mu, tolerance=o["fit_tolerance"], criterion=o["criterion"],
                scale=scale, solver=solver, warm=warm,
            )  # fmt: skip

    cpu, _ = best(fn, repeat)
    return len(tau) / cpu


def _rate(est, q, tau, repeat: int = 2, clock=time.process_time) -> float:
    """Samples per second of ``est.solve(est.build(q, ...))`` with torques ``tau``
    (``clock``: the process's CPU time, or the wall clock)."""
    best_ = np.inf
    for _ in range(repeat):
        t0 = clock()
        problem = est.build(q, 8.0, (0, 0, -9.81))
        if tau is not None:
            problem = dataclasses.replace(problem, tau=tau)
        est.solve(problem)
        best_ = min(best_, clock() - t0)
    return len(q) / best_


def solvers(finger, args) -> None:
    import numba

    from handmodel.estimation._relaxed_columns import columns

    P = softhand.DEFAULTS
    rng = np.random.default_rng(1)
    q = rng.uniform(0.05, 0.7, (args.batch, finger.n))
    lam = rng.uniform(0.1, 1.0, (args.batch, finger.m)) * (rng.random((args.batch, 3)) < 0.6)
    loads = np.einsum("nij,nj->ni", finger.reduced_jacobian(q), lam)
    q_log, tau_log = _log(finger, args.batch)
    nr = args.reference
    print(
        f"\n{'relaxed method':22s} {'torques':16s} {'reference /s':>13s} {'cold /s':>9s} "
        f"{'warm /s':>9s} {'x ref':>6s} {'estimate /s':>12s} {'2 thr wall /s':>14s}"
    )
    numba.set_num_threads(1)
    for label, kw in RELAXED.items():
        cases = (("random postures", q, None), ("midpoint loads", q, loads))
        for kind, qq, tau in (*cases, ("log, switching", q_log, tau_log)):
            ref = hm.ContactEstimator(finger, P.ligament(), P.r, solver="reference", **kw)
            fast = hm.ContactEstimator(finger, P.ligament(), P.r, solver="compiled", **kw)
            problem = fast.build(qq, 8.0, (0, 0, -9.81))
            tau = problem.tau if tau is None else tau
            cols = columns(fast, qq, problem.A)
            sub = columns(ref, qq[:nr], problem.A[:nr])
            r_ref = _solve_rate(ref, sub, tau[:nr], "reference", True, 1)
            cold = _solve_rate(fast, cols, tau, "compiled", False, args.repeat)
            warm = _solve_rate(fast, cols, tau, "compiled", True, args.repeat)
            whole = _rate(fast, qq, tau, args.repeat)
            numba.set_num_threads(2)
            two = _rate(fast, qq, tau, args.repeat, clock=time.perf_counter)
            numba.set_num_threads(1)
            print(
                f"{label:22s} {kind:16s} {r_ref:13.0f} {cold:9.0f} {warm:9.0f} "
                f"{warm / r_ref:6.0f} {whole:12.0f} {two:14.0f}"
            )
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def _steps(stream, q, f, g) -> tuple[np.ndarray, np.ndarray]:
    """Wall and thread-CPU time [us] of each ``stream.update``."""
    for s in range(min(50, len(q))):  # warm
        stream.update(q[s], f, g)
    wall, cpu = np.empty(len(q)), np.empty(len(q))
    for s in range(len(q)):
        t0, c0 = time.perf_counter(), time.thread_time()
        stream.update(q[s], f, g)
        wall[s], cpu[s] = time.perf_counter() - t0, time.thread_time() - c0
    return wall * 1e6, cpu * 1e6


def _kernel_calls(stream, q, f, g) -> tuple[np.ndarray, np.ndarray]:
    """Wall and thread-CPU time [us] of the compiled call alone inside each warm
    ``stream.update`` (the columns and the solve; the rest of the step is Python)."""
    kernel = stream._kernel
    real = kernel.stream_step
    wall, cpu = [], []

    def timed(*a):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = real(*a)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        return out

    stream._kernel = type("Timed", (), {"stream_step": staticmethod(timed), "OK": kernel.OK})
    try:
        for s in range(len(q)):
            stream.update(q[s], f, g)
    finally:
        stream._kernel = kernel
    return np.array(wall) * 1e6, np.array(cpu) * 1e6


def streaming(finger, args) -> None:
    from handmodel.estimation.relaxed_stream import RelaxedStreamingEstimator

    P = softhand.DEFAULTS
    g = np.array([0.0, 0.0, -9.81])
    paths = {
        "random postures": np.random.default_rng(2).uniform(0.05, 0.7, (args.stream, finger.n)),
        "smooth path": _log(finger, args.stream)[0],
    }
    print(
        f"\n{'streaming step':22s} {'postures':16s} {'start':9s} {'wall p50 [us]':>14s} "
        f"{'wall p99':>9s} {'cpu p50 [us]':>13s} {'cpu p99':>8s}"
    )
    for label, kw in RELAXED.items():
        est = hm.ContactEstimator(finger, P.ligament(), P.r, **kw)
        ref = hm.ContactEstimator(finger, P.ligament(), P.r, solver="reference", **kw)
        for kind, q in paths.items():
            rows = []
            for start in ("cold", "warm"):
                stream = RelaxedStreamingEstimator(est, warm_start=start == "warm")
                rows.append((start, *_steps(stream, q, 8.0, g)))
            wall, cpu = np.empty(args.reference), np.empty(args.reference)
            for s in range(args.reference):  # the reference: one estimate per sample
                t0, c0 = time.perf_counter(), time.thread_time()
                ref.estimate(q[s : s + 1], 8.0, g)
                wall[s], cpu[s] = time.perf_counter() - t0, time.thread_time() - c0
            rows.append(("reference", wall * 1e6, cpu * 1e6))
            rows.insert(2, ("kernel", *_kernel_calls(stream, q, 8.0, g)))
            for start, wall, cpu in rows:
                w50, w99 = np.percentile(wall, [50, 99])
                c50, c99 = np.percentile(cpu, [50, 99])
                print(
                    f"{label:22s} {kind:16s} {start:9s} {w50:14.1f} {w99:9.1f} "
                    f"{c50:13.1f} {c99:8.1f}"
                )


if __name__ == "__main__":
    sys.exit(main())
