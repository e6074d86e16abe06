"""``"auto"`` per sample, filtered and smoothed on the held-out simulated grasps as logs.

Each held-out grasp (:mod:`handmodel.sim.dataset`, split ``held_out``) is one run of
the MuJoCo gripper; its samples of one finger (the rows of one ``run`` with one
gravity in the finger's frame: the run's two fingers, :func:`logs`) in time order are
one log, ``dt`` apart (the data set's ``every``, 0.1 s; samples the rig did not settle on
are missing from it). Per design and estimator:

* **error**: median relative error, eq. (21), of the stacked in-plane force vectors
  (samples with more than 0.05 N in total), as ``benchmarks/bench_auto.py``;
* **detection**: fraction of (sample, phalanx) pairs whose contact state is right
  (contact probability above 0.5 against a true normal force above 0.05 N);
* **coverage**: fraction of (sample, phalanx) pairs whose true normal force lies in
  the 90 % credible interval;
* **jump**: median over consecutive sample pairs of a log of ``|F_t - F_{t-1}|``
  [N] (the stacked force vectors), for the estimate and, on the same pairs, for the
  truth (what the grasp itself moves);
* **CPU us/sample**: process CPU time per sample of the whole estimate (problem
  building included), the NumPy posterior path for all three (the temporal prior
  runs on it), so the ratios compare like with like.

``--hazard`` [1/s] is the temporal prior's rate of redraws of the contact
explanation. ``--stream N``: then the wall time of one
:class:`~handmodel.estimation.auto_stream.AutoStreamingEstimator` step (p50, p99)
over N samples of the SoftHand logs, per sample (compiled) and filtered (the NumPy
path).

    .venv/bin/python benchmarks/bench_temporal.py --data out/dataset [--hazard 0.3 1 3] [--runs 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel.estimation.temporal import TemporalPrior
from handmodel.sim import dataset

THRESHOLD = 0.05
#: The data set's sample interval [s] (``dataset.generate``'s ``every``).
DT = 0.1


def logs(s: dataset.GraspSamples) -> list[np.ndarray]:
    """The row indices of each log (one run, one finger), in time order: a run's rows
    are its first finger's samples then its second's, each with its own gravity in
    the finger's frame (the same to the last bits within a finger) and a tendon force
    that ramps up from the start."""
    out = []
    for run in np.unique(s.run):
        rows = np.flatnonzero(s.run == run)
        turned = np.any(np.diff(s.g[rows], axis=0) != 0, axis=1)
        new = np.r_[True, turned | (np.diff(s.f[rows]) < 0)]
        for part in np.split(rows, np.flatnonzero(new)[1:]):
            out.append(part)
    return out


def score(est, s, parts) -> dict:
    """Error, detection, coverage, jumps and CPU time of ``est`` on the logs ``parts``."""
    rel, on_ok, cover, jump, true_jump = [], [], [], [], []
    cpu = 0.0
    for rows in parts:
        t0 = time.process_time()
        res = est.estimate(s.q[rows], s.f[rows], s.g[rows])
        cpu += time.process_time() - t0
        N = len(rows)
        vec = res.vectors.reshape(N, -1)
        truth = s.vectors[rows].reshape(N, -1)
        size = np.linalg.norm(truth, axis=1)
        keep = size > THRESHOLD
        rel.append(np.linalg.norm(vec - truth, axis=1)[keep] / size[keep])
        normal = s.normal[rows]
        on_ok.append(((res.details.probability > 0.5) == (normal > THRESHOLD)).ravel())
        lo, hi = res.details.interval[..., 0], res.details.interval[..., 1]
        cover.append(((normal >= lo - 1e-9) & (normal <= hi + 1e-9)).ravel())
        jump.append(np.linalg.norm(np.diff(vec, axis=0), axis=1))
        true_jump.append(np.linalg.norm(np.diff(truth, axis=0), axis=1))
    n = sum(len(r) for r in parts)
    cat = np.concatenate
    return {
        "median": float(np.median(cat(rel))),
        "detection": float(np.mean(cat(on_ok))),
        "coverage": float(np.mean(cat(cover))),
        "jump": float(np.median(cat(jump))),
        "true_jump": float(np.median(cat(true_jump))),
        "us": 1e6 * cpu / n,
        "N": n,
    }


def stream_steps(s, parts, hazard: float, steps: int) -> list[tuple[str, float, float]]:
    """p50 and p99 wall time [us] of a stream step, per sample and filtered."""
    from handmodel.estimation.auto_stream import AutoStreamingEstimator

    rows = np.concatenate(parts)[:steps]
    P = s.parameters()
    est = hm.ContactEstimator(s.finger(), P.ligament(), P.r, method="auto")
    out = []
    for label, temporal in (
        ("per-sample (compiled)", None),
        (f"filtered h={hazard:g}", TemporalPrior(hazard, DT, "filter")),
    ):
        stream = AutoStreamingEstimator(est, temporal=temporal)
        stream.update(s.q[rows[0]], s.f[rows[0]], s.g[rows[0]])  # warm-up
        times = np.empty(len(rows))
        for i, r in enumerate(rows):
            t0 = time.perf_counter()
            stream.update(s.q[r], s.f[r], s.g[r])
            times[i] = time.perf_counter() - t0
        p50, p99 = np.percentile(times, [50, 99]) * 1e6
        out.append((label, float(p50), float(p99)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--hazard", type=float, nargs="+", default=[1.0], help="redraw rates [1/s]")
    ap.add_argument("--runs", type=int, default=0, help="first N logs per design (0: all)")
    ap.add_argument("--draws", type=int, default=200, help="posterior draws per sample")
    ap.add_argument("--stream", type=int, default=0, help="time N stream steps (0: none)")
    args = ap.parse_args(argv)
    import os

    print(f"load average {os.getloadavg()[0]:.1f}; dt {DT} s; hazard [1/s] in the name")
    head = f"{'design':14s} {'estimator':16s} {'logs':>4s} {'N':>5s} {'median rel':>10s} "
    print(head + f"{'detect':>7s} {'cover90':>8s} {'jump [N]':>9s} {'truth':>7s} {'CPU us':>8s}")
    for design in dataset.DESIGNS:
        path = args.data / f"{design}_held_out.npz"
        if not path.is_file():
            runs, seed = dataset.RUNS["held_out"], dataset.SEEDS["held_out"]
            dataset.generate(design, "held_out", runs, seed).save(path)
        s = dataset.load_samples(path)
        parts = logs(s)
        if args.runs:
            parts = parts[: args.runs]
        fg = s.finger()
        specs: dict[str, TemporalPrior | None] = {"per-sample": None}
        for h in args.hazard:
            specs[f"filtered h={h:g}"] = TemporalPrior(h, DT, "filter")
            specs[f"smoothed h={h:g}"] = TemporalPrior(h, DT, "smooth")
        P = s.parameters()  # the design's own moment arms and elastic field
        for label, temporal in specs.items():
            est = hm.ContactEstimator(
                fg,
                P.ligament(),
                P.r,
                method="auto",
                solver="reference",
                draws=args.draws,
                temporal=temporal,
            )
            est.estimate(s.q[:3], s.f[:3], s.g[:3])  # priors read, caches built
            m = score(est, s, parts)
            print(
                f"{design:14s} {label:16s} {len(parts):4d} {m['N']:5d} {m['median']:10.3f} "
                f"{m['detection']:7.3f} {m['coverage']:8.3f} {m['jump']:9.4f} "
                f"{m['true_jump']:7.4f} {m['us']:8.0f}"
            )
    if args.stream:
        s = dataset.load_samples(args.data / "softhand_held_out.npz")
        print(f"\nAutoStreamingEstimator step, softhand, {args.stream} samples: wall [us]")
        print(f"{'stream':24s} {'p50':>8s} {'p99':>8s}")
        for label, p50, p99 in stream_steps(s, logs(s), args.hazard[0], args.stream):
            print(f"{label:24s} {p50:8.0f} {p99:8.0f}")
    extra = " --hazard " + " ".join(f"{h:g}" for h in args.hazard)
    extra += f" --stream {args.stream}" if args.stream else ""
    extra += f" --runs {args.runs}" if args.runs else ""
    extra += f" --draws {args.draws}" if args.draws != 200 else ""
    print(f"\nrerun: {sys.executable} benchmarks/bench_temporal.py --data {args.data}{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
