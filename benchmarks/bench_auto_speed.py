"""Samples per second of ``method="auto"`` on the held-out SoftHand grasps, per prior.

The shipped prior against any other prior file (e.g. a previous one, to see what the
number of candidates costs): ``estimate`` on every held-out sample, after a 5-sample
warm-up call, best of ``--repeat`` runs, one process.

    .venv/bin/python benchmarks/bench_auto_speed.py [--data out/dataset] [--prior FILE ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from bench_auto import held_out

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.prior import ContactPrior, bundled_prior


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--prior", type=Path, nargs="*", default=[], help="other prior files")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    s = held_out(args.data, "softhand")  # generated there first if missing
    P = softhand.DEFAULTS
    priors = [("shipped", bundled_prior("softhand"))]
    priors += [(str(p), ContactPrior.load(p)) for p in args.prior]
    print(f"{'prior':40s} {'candidates':>18s} {'N':>6s} {'samples/s':>10s}")
    for label, prior in priors:
        est = hm.ContactEstimator(s.finger(), P.ligament(), P.r, method="auto", prior=prior)
        est.estimate(s.q[:5], s.f[:5], s.g[:5])
        best = 0.0
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            est.estimate(s.q, s.f, s.g)
            best = max(best, s.size / (time.perf_counter() - t0))
        shape = f"{prior.locations.shape[1]}x{prior.ratios.shape[1]}"
        if prior.joint:
            shape += f", joint {max(len(c.weights) for c in prior.joint)}"
        print(f"{label:40s} {shape:>18s} {s.size:6d} {best:10.0f}")
    extra = ("--prior " + " ".join(str(p) for p in args.prior)) if args.prior else ""
    print(f"\nrerun: {sys.executable} benchmarks/bench_auto_speed.py --data {args.data} {extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
