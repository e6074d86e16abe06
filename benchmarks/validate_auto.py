"""The ``"auto"`` prior's model choices, compared on the validation split only.

The validation protocol of :mod:`handmodel.sim.fit_prior`: about 20 % of the training
runs are held out (:func:`~handmodel.sim.fit_prior.validation_split`); each candidate
setting (positions ``L`` and ratios ``R`` per phalanx, ``LxRs``: force scales per
touching subset; ``LxRjK``: ``K`` joint candidates per touching subset; ``...bB``:
``B`` posture bins, :func:`~handmodel.sim.fit_prior.fit_binned`;
``.../s/w``: the torque noise a mixture with a second component of
``s`` times the scale and weight ``w``) is fitted on the other runs
(:func:`~handmodel.sim.fit_prior.fit_binned`), its torque noise calibrated on the
validation runs (:func:`~handmodel.sim.fit_prior.calibrate_noise`), and scored there
with the metrics of ``benchmarks/bench_auto.py``. The held-out split is not read.
``--by-radius``: the validation runs are instead those of two bands of radii
(:func:`~handmodel.sim.fit_prior.radius_split`): objects of sizes the fit never saw, as
on the held-out split.

    .venv/bin/python benchmarks/validate_auto.py [--data out/dataset] [--grid 3x3 2x2s]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from bench_auto import score

import handmodel as hm
from handmodel.estimation.posterior import TorqueNoise
from handmodel.sim import dataset
from handmodel.sim.fit_prior import calibrate_noise, fit_binned, radius_split, validation_split


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--every", type=int, default=2, help="score every k-th validation sample")
    ap.add_argument(
        "--grid",
        nargs="*",
        default=["2x2", "2x2j8", "2x2j16", "2x2j32", "2x2j48", "2x2j64"],
        help="LxR[s][jK][bB][/s/w]",
    )
    ap.add_argument("--designs", nargs="*", default=list(dataset.DESIGNS))
    ap.add_argument("--points", nargs="*", default=["mean", "median", "geomedian", "relative"])
    ap.add_argument(
        "--by-radius",
        action="store_true",
        help="validate on runs of unseen radii (fit_prior.radius_split), not random runs",
    )
    args = ap.parse_args(argv)
    print(f"{'design':14s} {'LxR':>11s} {'point':>9s} {'noise':>8s} {'N':>5s} ", end="")
    print(f"{'median rel':>10s} ", end="")
    print(f"{'detect':>7s} {'cover90':>8s} {'(touching)':>10s} {'samples/s':>10s}")
    for design in args.designs:
        train = dataset.load_samples(args.data / f"{design}_train.npz")
        fit, val = radius_split(train) if args.by_radius else validation_split(train)
        idx = np.arange(0, val.size, args.every)
        for spec in args.grid:
            shape, *tail = spec.split("/")
            shape, _, bins = shape.partition("b")
            shape, _, joint = shape.partition("j")
            by_subset = shape.endswith("s")
            shape = shape.rstrip("s")
            L, R = (int(v) for v in shape.split("x"))
            mix = {"scales": (1.0,), "weights": (1.0,)}
            if tail:  # LxR/s/w: a second noise component of scale s and weight w
                s2, w2 = float(tail[0]), float(tail[1])
                mix = {"scales": (1.0, s2), "weights": (1.0 - w2, w2)}
            prior = fit_binned(
                fit,
                int(bins or 1),
                locations=L,
                ratios=R,
                by_subset=by_subset,
                joint=int(joint or 0),
            )
            noise = calibrate_noise(prior, val, **mix)
            for point in args.points:
                est = hm.ContactEstimator(
                    val.finger(),
                    val.parameters().ligament(),
                    val.parameters().r,
                    method="auto",
                    prior=prior,
                    torque_noise=TorqueNoise(noise, mix["scales"], mix["weights"]),
                    point=point,
                )
                t0 = time.perf_counter()
                res = est.estimate(val.q[idx], val.f[idx], val.g[idx])
                rate = len(idx) / (time.perf_counter() - t0)
                m = score(res, val.normal[idx], val.vectors[idx])
                print(
                    f"{design:14s} {spec:>11s} {point:>9s} {noise:8.2e} {len(idx):5d} "
                    f"{m['median']:10.3f} {m['detection']:7.3f} {m['coverage']:8.3f} "
                    f"{m['coverage_touching']:10.3f} {rate:10.0f}",
                    flush=True,
                )
    print(f"\nrerun: {sys.executable} benchmarks/validate_auto.py --data {args.data}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
