"""IMU filter throughput and accuracy, and the whole log-to-forces chain on a long log.

Part 1: the paper's Mahony filter (this package, vectorised over IMUs), the ``ahrs``
package's Mahony, and VQF (offline) on the same synthetic free closure of the bundled
SoftHand finger (base IMU + 3 phalanx IMUs, 1 kHz, noise and gyroscope bias): samples
per second (one sample = all 4 IMUs) and joint-angle error.

Part 2: the whole chain (read the CSV log, filter, joint angles, estimate, write the
forces CSV) on a shorter 1 kHz log, per stage (best of 3 runs), extrapolated linearly to a 1-hour
1 kHz log (3.6 M samples); every stage is linear in the number of samples. The machine
is shared: compare ratios within one run.

    .venv/bin/python benchmarks/bench_filters.py [--seconds 60] [--full]

``--full`` (part 3) also runs ``handmodel estimate`` on a real 1-hour NPZ log (a 64 s
synthetic log tiled; about 1 GB on disk in a temporary folder, several GB of memory).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel import cli
from handmodel.designs.softhand import DEFAULTS
from handmodel.sensing import filters, imu, logs, synthetic

G = (0.0, 0.0, -9.81)
RATE = 1000.0
NOISE = {"acc_noise": 0.02, "gyr_noise": 0.002, "gyr_bias": 0.002}
HOUR = 3_600_000


def closure(finger, seconds: float):
    t = np.arange(0.0, seconds, 1 / RATE)
    period = min(seconds, 8.0)
    f = 1.2 + 6.8 * np.sin(np.pi * t / period) ** 2
    q = synthetic.free_closure(finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    return t, q, f


def part1(finger) -> None:
    t, q, _ = closure(finger, 20.0)
    s = synthetic.imu_readings(finger, t, q, G, rng=0, **NOISE)
    truth = finger.relative_angles(q)
    sizes = {"vqf": len(t), "mahony": len(t), "ahrs": 3000}
    print(f"Part 1: filters on a 1 kHz free closure, {finger.m + 1} IMUs, noise {NOISE}")
    head = f"{'filter':<10}{'samples':>9}{'time [s]':>10}{'samples/s':>12}"
    head += f"{'max err [deg]':>15}{'rms err [deg]':>15}"
    print(head)
    print("-" * len(head))
    rates = {}
    for name, n in sizes.items():
        t0 = time.perf_counter()
        Q = filters.orientations(t[:n], s.gyr[:n], s.acc[:n], name)
        dt = time.perf_counter() - t0
        err = np.degrees(np.abs(imu.joint_angles(finger, Q).theta - truth[:n]))
        rates[name] = n / dt
        print(
            f"{name:<10}{n:>9}{dt:>10.3f}{n / dt:>12.0f}{err.max():>15.3f}"
            f"{np.sqrt(np.mean(err**2)):>15.3f}"
        )
    print("-" * len(head))
    print(
        f"VQF / Mahony throughput: {rates['vqf'] / rates['mahony']:.1f} x; "
        f"Mahony / ahrs: {rates['mahony'] / rates['ahrs']:.1f} x "
        "(ahrs on its first 3000 samples only: the error columns are not comparable)"
    )


def part2(finger, seconds: float) -> None:
    t, q, f = closure(finger, seconds)
    N = len(t)
    log = synthetic.synthetic_log(finger, t, q, f, G, motor=DEFAULTS.motor(), rng=1, **NOISE)
    model = Path(__file__).resolve().parent.parent / "urdf" / "softhand_finger.toml"
    with tempfile.TemporaryDirectory() as d:
        src = logs.write_log(Path(d) / "log.csv", log)
        npz = logs.write_log(Path(d) / "log.npz", log)
        size = src.stat().st_size
        stages = {}

        def best(name, fn, repeat=3):
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                out = fn()
                times.append(time.perf_counter() - t0)
            stages[name] = min(times)
            return out

        best("read CSV log", lambda: logs.read_log(src))
        back = best("read NPZ log", lambda: logs.read_log(npz))
        Q = best("VQF filter", lambda: filters.orientations(back.time, back.gyr, back.acc, "vqf"))
        post = best("joint angles, gravity", lambda: imu.joint_angles(finger, Q))
        est = hm.ContactEstimator(finger, DEFAULTS.ligament(), DEFAULTS.r)
        fm = DEFAULTS.motor().force(back.current)

        def estimate():
            for s in range(0, N, 20000):
                sl = slice(s, min(s + 20000, N))
                est.estimate(post.q[sl], fm[sl], g=post.gravity[sl])

        best("estimate (paper)", estimate)
        zeros, header = np.zeros((N, 16)), ["a [-]"] * 16
        best("write forces CSV", lambda: logs.write_table(Path(d) / "x.csv", header, zeros))
        best("write forces NPZ", lambda: logs.write_table(Path(d) / "x.npz", header, zeros))
        clis = {}
        for a, b in ((src, "o.csv"), (npz, "o.npz")):
            t0 = time.perf_counter()
            rc = cli.main(
                ["estimate", "--model", str(model), "--log", str(a), "--out", str(Path(d) / b)]
            )
            clis[f"CLI {a.suffix[1:]} -> {b[-3:]}"] = time.perf_counter() - t0
            assert rc == 0
    print(
        f"\nPart 2: whole chain on a {seconds:g} s, 1 kHz log ({N} samples, "
        f"CSV {size / 1e6:.1f} MB)"
    )
    head = f"{'stage':<24}{'time [s]':>10}{'us/sample':>11}{'3.6 M samples [s]':>19}"
    print(head)
    print("-" * len(head))
    for name, v in stages.items():
        print(f"{name:<24}{v:>10.3f}{1e6 * v / N:>11.2f}{v * HOUR / N:>19.1f}")
    print("-" * len(head))
    core = ("VQF filter", "joint angles, gravity", "estimate (paper)")
    for label, io in (("CSV", ("read CSV log", "write forces CSV")),
                      ("NPZ", ("read NPZ log", "write forces NPZ"))):  # fmt: skip
        total = sum(stages[k] for k in (*core, *io))
        print(
            f"{'chain, ' + label + ' in/out':<24}{total:>10.3f}{1e6 * total / N:>11.2f}"
            f"{total * HOUR / N:>19.1f}"
        )
    for label, v in clis.items():
        print(f"{label:<24}{v:>10.3f}{1e6 * v / N:>11.2f}{v * HOUR / N:>19.1f}")
    print(
        "(stages: best of 3 runs; CLI: one run each, including model and URDF loading;\n"
        " extrapolated linearly from the measured log; the goal is < 30 s for 3.6 M)"
    )


def part3(finger) -> None:
    """The CLI on a real 3.6 M-sample NPZ log: a 64 s log (8 s closures) tiled."""
    t, q, f = closure(finger, 64.0)
    n = len(t)
    base = synthetic.synthetic_log(finger, t, q, f, G, motor=DEFAULTS.motor(), rng=2, **NOISE)
    header, data = base.header_and_data()
    reps = -(-HOUR // n)
    big = np.tile(data, (reps, 1))[:HOUR]
    big[:, 0] = np.arange(HOUR) / RATE
    model = Path(__file__).resolve().parent.parent / "urdf" / "softhand_finger.toml"
    with tempfile.TemporaryDirectory() as d:
        src = logs.write_table(Path(d) / "hour.npz", header, big)
        del big
        t0 = time.perf_counter()
        rc = cli.main(
            ["estimate", "--model", str(model), "--log", str(src), "--out", str(Path(d) / "f.npz")]
        )
        dt = time.perf_counter() - t0
        assert rc == 0
    print(f"\nPart 3: handmodel estimate on a 1-hour 1 kHz NPZ log ({HOUR} samples): {dt:.1f} s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the part-2 log")
    ap.add_argument(
        "--full", action="store_true", help="also run the CLI on a real 3.6 M-sample log"
    )
    args = ap.parse_args(argv)
    finger = hm.softhand.finger()
    part1(finger)
    part2(finger, args.seconds)
    if args.full:
        part3(finger)
    print("rerun: .venv/bin/python benchmarks/bench_filters.py " + " ".join(sys.argv[1:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
