"""Identify the ligament parameters k and P from a free closure (paper Sec. VII.C, Fig. 9).

A synthetic free closure of the bundled SoftHand finger: the tendon force rises and
falls, the finger closes with no contact, the IMUs (with noise and gyroscope bias) and
the motor current (with noise) are recorded. VQF gives the orientations, the IMUs the
joint angles; then both calibration methods fit k and P to the same samples, every
sample as eq. (28) is printed:

* ``lattice``: the paper's exhaustive lattice plus a gradient refinement;
* ``fast``: the exact structured solution (the cost separates per joint and the
  ligament torque is linear in (k, k P)).

Last, the optional filter: the fast fit without the samples in the first ``3 / ks`` rad
of each joint (``min_angle="auto"``), where the joint-limit factor is steep.

Run from the repository root::

    .venv/bin/python examples/calibrate_free_closure.py --out /tmp/calibration
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel.designs.softhand import DEFAULTS
from handmodel.sensing import filters, imu, synthetic

G = (0.0, 0.0, -9.81)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="folder for the Fig. 9 plot")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    finger = hm.softhand.finger()
    t = np.arange(0.0, 8.0, 1e-3)  # 8 s at 1 kHz
    f = 1.2 + 6.8 * np.sin(np.pi * t / 8.0) ** 2  # tendon force [N]
    q_true = synthetic.free_closure(finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    s = synthetic.imu_readings(
        finger, t, q_true, G, acc_noise=0.02, gyr_noise=0.002, gyr_bias=0.002, rng=args.seed
    )
    q = imu.joint_angles(finger, filters.orientations(t, s.gyr, s.acc)).q
    motor = DEFAULTS.motor()
    current = synthetic.motor_current(f, motor, noise=0.002, rng=args.seed + 1)  # [A]

    print(f"free closure: {len(t)} samples; joint-angle error of the IMU chain "
          f"{np.degrees(np.abs(q - q_true).max()):.3f} deg (max)")  # fmt: skip
    print(f"truth: k = {list(DEFAULTS.k)} N/m, P = {list(DEFAULTS.P)}\n")
    results = {}
    for method in ("lattice", "fast"):
        t0 = time.perf_counter()
        cal = hm.calibrate(
            finger,
            q,
            motor.force(current),
            transmission=DEFAULTS.r,
            R=DEFAULTS.R,
            beta=DEFAULTS.beta,
            ks=DEFAULTS.ks,
            g=G,
            method=method,
        )
        results[method] = (time.perf_counter() - t0, cal)
        print(cal.summary())
        print(_errors(cal))
        print(f"wall time {results[method][0]:.4f} s\n")
    (t_lat, lat), (t_fast, fast) = results["lattice"], results["fast"]
    print(f"fast is {t_lat / t_fast:.0f}x faster; cost lattice / fast - 1 = "
          f"{lat.cost / fast.cost - 1:+.2e}")  # fmt: skip
    kw = {"R": DEFAULTS.R, "beta": DEFAULTS.beta, "ks": DEFAULTS.ks, "g": G}
    auto = hm.calibrate(finger, q, motor.force(current), DEFAULTS.r, min_angle="auto", **kw)
    print('\nwith min_angle="auto" (samples near the joint limit left out):')
    print(auto.summary())
    print(_errors(auto))
    try:
        path = fast.plot(out / "fig9.png", time=t, names=["proximal", "middle", "distal"])
        print(f"Fig. 9: {path}")
    except hm.OptionalDependencyError as e:
        print(e)
    return 0


def _errors(cal) -> str:
    """The fitted parameters' relative errors against the truth [%]."""
    ek = 100 * np.abs(np.asarray(cal.k) / np.asarray(DEFAULTS.k) - 1)
    eP = 100 * np.abs(np.asarray(cal.P) / np.asarray(DEFAULTS.P) - 1)
    return (
        "error k [%]  " + "  ".join(f"{v:10.3f}" for v in ek) + "\n"
        "error P [%]  " + "  ".join(f"{v:10.3f}" for v in eP)
    )


if __name__ == "__main__":
    raise SystemExit(main())
