"""Time per sample of every estimator, the relaxed ones included, on the same postures.

The bundled SoftHand finger at N random postures under one tendon force; each method
builds and solves the whole batch. Times are the median of a few runs within this one
process; compare the ratios, not the absolute values (the comparison of
``handmodel reproduce compare`` reports the same per family).

    .venv/bin/python benchmarks/bench_relaxed.py [--samples 200] [--repeat 3]
"""

from __future__ import annotations

import argparse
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
    args = ap.parse_args(argv)
    finger = softhand.finger()
    P = softhand.DEFAULTS
    q = np.random.default_rng(0).uniform(0.05, 0.7, (args.samples, finger.n))
    rows = []
    for label, kw in METHODS.items():
        est = hm.ContactEstimator(finger, P.ligament(), P.r, **kw)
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
    print(f"\nrerun: .venv/bin/python benchmarks/bench_relaxed.py --samples {args.samples}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
