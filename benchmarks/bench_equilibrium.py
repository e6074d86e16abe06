"""Equilibria per second: the batched quasi-static solver against a per-case scipy loop.

Random cases on the bundled SoftHand finger: tendon force, gravity, and on every phalanx
a contact force with normal and tangential parts plus a pure moment. The batched solver
(:class:`handmodel.sim.QuasiStaticSolver`) solves all of them at once; the baseline
solves a subset one case at a time with ``scipy.optimize.least_squares`` (bounded, same
residual function, same tolerance target) and its rate is extrapolated. Rates are
compared within this one run, per second of this process's CPU time, with BLAS held to
one thread.

Rerun: ``.venv/bin/python benchmarks/bench_equilibrium.py [--cases 100000] [--baseline 200]``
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

from handmodel.designs import softhand  # noqa: E402
from handmodel.sim import Loads, QuasiStaticSolver  # noqa: E402

G = (0.0, 0.0, -9.81)
#: Tolerance the scipy loop is judged by [N m] (its bounded iterates stop ~1e-8 rad
#: inside a stop); the batched solver is judged by its own 1e-12 N m.
SCIPY_TOL = 1e-9


def cases(finger, N: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    f = rng.uniform(4.0, 10.0, N)
    normal = rng.uniform(0.0, 0.4, (N, finger.m))
    tangential = rng.uniform(-0.1, 0.1, (N, finger.m))
    moment = rng.uniform(-1e-3, 1e-3, (N, finger.m))
    return f, Loads.from_contact_forces(finger, normal, tangential, moment)


def scipy_loop(solver: QuasiStaticSolver, f, loads: Loads, idx):
    """Per case: ``scipy.optimize.least_squares`` on the natural map of the stops,
    ``phi(q) = q - clip(q + R(q) / s, l, u)`` (zero exactly at an equilibrium with stops;
    ``s`` [N m/rad] a stiffness scale), within the limits; returns postures and time."""
    from scipy.optimize import least_squares

    lo, hi = solver.lower, solver.upper
    s_scale = 0.05
    out = np.empty((len(idx), solver.finger.n))
    t0, c0 = time.perf_counter(), time.process_time()
    for row, s in enumerate(idx):
        one = loads.take([s])

        def fun(q, s=s, one=one):
            R = solver.residual(q, f[s], one, G)
            return q - np.clip(q + R / s_scale, lo, hi)

        sol = least_squares(
            fun, (lo + hi) / 2, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
        out[row] = sol.x
    return out, time.perf_counter() - t0, time.process_time() - c0


def violation(solver: QuasiStaticSolver, q, f, loads: Loads) -> np.ndarray:
    """Largest net force on a coordinate that is not held by its stop [N m] (``q``
    within 1e-7 rad of a limit counts as on it: scipy's bounded solver stays inside)."""
    q = np.where(q - solver.lower < 1e-7, solver.lower, q)
    q = np.where(solver.upper - q < 1e-7, solver.upper, q)
    R = solver.residual(q, f, loads, G)
    held = ((q <= solver.lower) & (R <= 0)) | ((q >= solver.upper) & (R >= 0))
    return np.where(held, 0.0, np.abs(R)).max(axis=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100_000, help="cases for the batched solver")
    ap.add_argument("--baseline", type=int, default=200, help="cases for the scipy loop")
    args = ap.parse_args(argv)

    p = softhand.DEFAULTS
    finger = softhand.finger()
    solver = QuasiStaticSolver(finger, p.ligament(), p.r)
    f, loads = cases(finger, args.cases)

    probe = np.random.default_rng(1).uniform(0.0, 0.7, (2000, finger.n))
    t0 = time.perf_counter()
    finger.kinematics(probe)
    kin_us = (time.perf_counter() - t0) / len(probe) * 1e6

    t0, c0 = time.perf_counter(), time.process_time()
    eq = solver.equilibrium(f, loads, g=G)
    t_batch, c_batch = time.perf_counter() - t0, time.process_time() - c0

    idx = np.arange(min(args.baseline, args.cases))
    q_scipy, t_loop, c_loop = scipy_loop(solver, f, loads, idx)
    scipy_viol = violation(solver, q_scipy, f[idx], loads.take(idx))
    agree = np.abs(q_scipy - eq.q[idx]).max()

    rate_batch, rate_loop = args.cases / c_batch, len(idx) / c_loop
    rows = [
        ("batched projected Newton", args.cases, t_batch, c_batch, rate_batch,
         eq.converged.mean(), eq.max_residual.max()),
        ("per-case scipy least_squares", len(idx), t_loop, c_loop, rate_loop,
         np.mean(scipy_viol <= SCIPY_TOL), scipy_viol.max()),
    ]  # fmt: skip
    print(f"Finger.kinematics: {kin_us:.2f} us/posture (2000-posture batch)")
    head = f"{'solver':<30}{'cases':>8}{'wall [s]':>10}{'CPU [s]':>9}{'equilibria/s':>14}"
    head += f"{'converged':>11}{'max |R| [N m]':>15}"
    print(head)
    print("-" * len(head))
    for name, n, t, c, rate, conv, res in rows:
        print(f"{name:<30}{n:>8d}{t:>10.3f}{c:>9.3f}{rate:>14.0f}{conv:>11.3f}{res:>15.2e}")
    print("-" * len(head))
    print("equilibria/s: per second of this process's CPU time (one core; the wall time")
    print("also counts other processes sharing the machine)")
    print(f"converged: max |R| on coordinates not held by a stop <= {solver.tol:g} N m "
          f"(batched), <= {SCIPY_TOL:g} N m (scipy)")  # fmt: skip
    print(f"speed-up (batched / per-case): {rate_batch / rate_loop:.0f}x")
    print(f"cases at a joint stop: {np.mean(~eq.interior):.3f}; mean Newton iterations "
          f"{eq.iterations.mean():.2f}; |q_batched - q_scipy| max {agree:.1e} rad")  # fmt: skip
    print(f"goal: >= 20000 equilibria/s and >= 50x; rerun: {' '.join(['python', *sys.argv])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
