"""Time per sample of every estimator, the relaxed ones included, on the same postures.

The bundled SoftHand finger at N random postures under one tendon force; each method
builds and solves the whole batch. Times are the median of a few runs within this one
process; compare the ratios, not the absolute values (the comparison of
``handmodel reproduce compare`` reports the same per family).

Then the relaxed estimators' two solvers (``solver="reference"``, SciPy, the baseline;
``"compiled"``, numba) on the same cases, in samples per second of the process's CPU
time with 1 numba thread: the solve alone (columns given) for the reference, and for
the compiled solver cold (every sample from scratch) and warm (each sample from the
previous sample's active sets); then the whole ``estimate`` (the problem built in
compiled code, :mod:`handmodel.estimation.relaxed_fused`, its columns, the solve, the
flags; with the torques of the kind replacing the built ones), with 1 thread and with
2 (wall clock, which another process's load slows down). Three kinds of torques:
those of random postures (mostly explained by no simple contact model: ``located``
ends on its most relaxed one), random midpoint loads (``J_r^T lambda``,
``lambda >= 0``: H1*, H2* hold), both shuffled, and a log-like stream (a smooth
posture path whose contacts switch on and off every 40 samples). Then the per-sample
step of
:class:`~handmodel.estimation.relaxed_stream.RelaxedStreamingEstimator`, cold and warm,
on random postures and on a smooth path: median and 99th percentile, wall clock and
the thread's CPU time (on a loaded machine the wall clock's tail is the scheduler's),
with the one compiled call inside the warm step ("kernel": the sample's problem and
its solve) and the reference's one-sample ``estimate`` in the same run. Last, the
issue's goals: the whole batch estimate >= 100 k samples/s (CPU time, 1 thread) and
the warm streaming step <= 100 us at p99, each row marked met or not.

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
    batch = solvers(finger, args)
    stream = streaming(finger, args)
    summary(batch, stream)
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
    """Samples per second of the whole ``est.estimate(q, ...)`` (``clock``: the
    process's CPU time, or the wall clock); with torques ``tau`` given, of the same
    steps with the built problem's torques replaced by them (the compiled building of
    :mod:`handmodel.estimation.relaxed_fused` where it runs, as ``estimate`` does)."""
    from handmodel.estimation.relaxed_fused import fused_relaxed

    g = np.array([0.0, 0.0, -9.81])
    best_ = np.inf
    for _ in range(repeat):
        t0 = clock()
        if tau is None:
            est.estimate(q, 8.0, g)
        else:
            prepared = fused_relaxed(est)
            problem = None
            if prepared is not None:
                problem = prepared.problem(est, q, np.full(len(q), 8.0), g)
            if problem is None:
                problem = est.build(q, 8.0, g)
            est.solve(dataclasses.replace(problem, tau=tau))
        best_ = min(best_, clock() - t0)
    return len(q) / best_


def solvers(finger, args) -> list:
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
    goals = []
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
            whole = _rate(fast, qq, None if kind == "random postures" else tau, args.repeat)
            numba.set_num_threads(2)
            given = None if kind == "random postures" else tau
            two = _rate(fast, qq, given, args.repeat, clock=time.perf_counter)
            numba.set_num_threads(1)
            print(
                f"{label:22s} {kind:16s} {r_ref:13.0f} {cold:9.0f} {warm:9.0f} "
                f"{warm / r_ref:6.0f} {whole:12.0f} {two:14.0f}"
            )
            goals.append((label, kind, whole))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return goals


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
    ``stream.update`` (the sample's problem, its columns and the solve in one call; the
    rest of the step is Python)."""
    real = stream._step
    wall, cpu = [], []

    def timed(*a):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = real(*a)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        return out

    stream._step = timed
    try:
        for s in range(len(q)):
            stream.update(q[s], f, g)
    finally:
        stream._step = real
    return np.array(wall) * 1e6, np.array(cpu) * 1e6


def streaming(finger, args) -> list:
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
    goals = []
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
                if start == "warm":
                    goals.append((label, kind, w50, w99, c50, c99))
    return goals


def summary(batch: list, stream: list) -> None:
    """The issue's goals for the relaxed estimators: the whole batch ``estimate``
    (1 thread, CPU time) >= 100 k samples/s, the warm streaming step <= 100 us at p99."""
    import os

    print(f"\ngoals (load average {os.getloadavg()[0]:.1f}; CPU time is what another process's")
    print("load changes least, the wall clock's tail is the scheduler's on a loaded machine)")
    print(f"{'whole batch estimate':22s} {'torques':16s} {'samples/s':>10s} {'goal':>8s}  met")
    for label, kind, rate in batch:
        print(f"{label:22s} {kind:16s} {rate:10.0f} {100000:8d}  {'yes' if rate >= 1e5 else 'no'}")
    print(
        f"{'streaming step (warm)':22s} {'postures':16s} {'wall p50':>9s} {'wall p99':>9s} "
        f"{'cpu p50':>8s} {'cpu p99':>8s} {'goal p99':>9s}  met (cpu / wall)"
    )
    for label, kind, w50, w99, c50, c99 in stream:
        met = f"{'yes' if c99 <= 100 else 'no'} / {'yes' if w99 <= 100 else 'no'}"
        print(
            f"{label:22s} {kind:16s} {w50:9.1f} {w99:9.1f} {c50:8.1f} {c99:8.1f} {100:9d}  {met}"
        )


if __name__ == "__main__":
    sys.exit(main())
