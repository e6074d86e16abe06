"""Calibration: the paper's lattice + gradient refinement against the structured fast fit.

Both fit the same 10 000-sample free-closure log of the bundled SoftHand finger (IMU
readings with noise and gyroscope bias through VQF, motor current with noise), to the
same cost ``sum ||r f - E(q) - G(q)||^2``. Wall times are the median of a few runs
within this one process; compare the ratio, not the absolute values.

Lattice resolution: the paper's lattice over k in [0, 30] N/mm and P in [0, 3] per joint
is 6-dimensional; at n points per axis it costs n^6 evaluations of the cost over the
whole log. This benchmark uses 4 points per axis (4^6 = 4096 lattice points), then
L-BFGS-B.

    .venv/bin/python benchmarks/bench_calibration.py [--samples 10000] [--lattice 4]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import handmodel as hm
from handmodel.designs.softhand import DEFAULTS
from handmodel.estimation.calibration import fit_ligament
from handmodel.sensing import filters, imu, synthetic

G = (0.0, 0.0, -9.81)


def make_log(n: int, seed: int = 0):
    finger = hm.softhand.finger()
    t = np.linspace(0.0, n / 1000.0, n)  # 1 kHz
    f = 1.2 + 6.8 * np.sin(np.pi * t / t[-1]) ** 2
    q = synthetic.free_closure(finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    s = synthetic.imu_readings(
        finger, t, q, G, acc_noise=0.02, gyr_noise=0.002, gyr_bias=0.002, rng=seed
    )
    post = imu.joint_angles(finger, filters.orientations(t, s.gyr, s.acc))
    motor = DEFAULTS.motor()
    fm = motor.force(synthetic.motor_current(f, motor, noise=0.002, rng=seed + 1))
    return finger, post.q, fm


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--lattice", type=int, default=4, help="points per lattice axis")
    args = ap.parse_args(argv)
    finger, q, f = make_log(args.samples)
    kw = {"R": DEFAULTS.R, "beta": DEFAULTS.beta, "ks": DEFAULTS.ks}
    lat = (args.lattice, args.lattice)

    def full(method, repeat):
        return timed(
            lambda: hm.calibrate(finger, q, f, DEFAULTS.r, g=G, method=method, lattice=lat, **kw),
            repeat,
        )

    t_fast, c_fast = full("fast", 5)
    t_lat, c_lat = full("lattice", 1)
    target = c_fast.target
    t_fit_fast, _ = timed(lambda: fit_ligament(q, target, method="fast", **kw), 20)
    t_fit_lat, _ = timed(lambda: fit_ligament(q, target, method="lattice", lattice=lat, **kw), 1)

    print(
        f"calibration on a {args.samples}-sample free closure (noisy IMUs via VQF, noisy "
        f"current); lattice {args.lattice} points per axis = {args.lattice**6} points"
    )
    head = f"{'method':<10}{'calibrate [s]':>15}{'fit only [s]':>14}{'cost [N^2 m^2]':>17}"
    head += f"{'evals':>8}   k [N/m], P"
    print(head)
    print("-" * len(head))
    for name, tt, tf, c in (
        ("lattice", t_lat, t_fit_lat, c_lat),
        ("fast", t_fast, t_fit_fast, c_fast),
    ):
        print(
            f"{name:<10}{tt:>15.4f}{tf:>14.5f}{c.cost:>17.6e}{c.evaluations:>8}   "
            f"{np.round(c.k, 2).tolist()}, {np.round(c.P, 4).tolist()}"
        )
    print("-" * len(head))
    print(f"speed-up, whole calibrate() (includes G(q) for both): {t_lat / t_fast:8.1f} x")
    print(f"speed-up, fit only:                                   {t_fit_lat / t_fit_fast:8.1f} x")
    print(
        f"cost lattice / fast - 1: {c_lat.cost / c_fast.cost - 1:+.3e} (>= 0: fast is the optimum)"
    )
    print(f"truth: k = {list(DEFAULTS.k)} N/m, P = {list(DEFAULTS.P)}")
    print("rerun: .venv/bin/python benchmarks/bench_calibration.py " + " ".join(sys.argv[1:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
