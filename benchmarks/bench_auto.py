"""The ``"auto"`` estimator on held-out simulated grasps, on the Fig. 4 setup, and its speed.

1. **Held-out MuJoCo grasps** (:mod:`handmodel.sim.dataset`, split ``held_out``: object
   sizes and contact stiffness the prior never saw, other seeds), per design: ``paper``,
   ``located`` with ``criterion="contacts"`` and ``friction=1`` (the best relaxed
   setting of the comparison), and ``auto`` with the shipped prior. Metrics as in
   ``handmodel reproduce compare``: median relative error, eq. (21), over the stacked
   in-plane force vectors (cases with more than 0.05 N in total); detection: the
   fraction of (sample, phalanx) pairs whose contact state is right (true: normal force
   above 0.05 N; estimated: above 0.05 N, or for ``auto`` a contact probability above
   0.5); coverage: the fraction of (sample, phalanx) pairs whose true normal force lies
   in ``auto``'s 90 % credible interval (all pairs, and the touching ones). Then, per
   design, ``auto`` against the goals (error at most half ``paper``'s, detection >= 0.95,
   coverage 85-95 %), and the median error of ``paper`` and ``auto`` per object shape.
2. **Fig. 4 setup** (:class:`handmodel.paper.fig4.Fig4Setup`), where H1*/H2* hold
   (``gamma = 0``, ``M = 0``): one midpoint normal force per case, the posture from the
   quasi-static solver; the error of ``paper`` (exact), of ``auto`` with its shipped
   prior (its torque noise calibrated on the MuJoCo grasps), and of ``auto`` told the
   torques are exact to 1e-6 N m (the solver's are to 1e-12).
3. **Speed**: samples per second of each estimator on the held-out samples
   (build + solve after a 5-sample warm-up call, wall clock of this process; compare
   within one run).

The samples are read from ``--data`` (``python -m handmodel.sim.dataset --out DIR``
writes them); missing files are generated there first (MuJoCo, a few minutes).

    .venv/bin/python benchmarks/bench_auto.py [--data out/dataset] [--every 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel.sim import dataset

THRESHOLD = 0.05
SPECS = {
    "paper": {"method": "paper"},
    "located (contacts, mu=1)": {
        "method": "located",
        "friction": 1.0,
        "criterion": "contacts",
        "fit_tolerance": 1e-2,
    },
    "auto": {"method": "auto"},
}


def held_out(folder: Path, design: str) -> dataset.GraspSamples:
    """The held-out samples of a design, generated into ``folder`` if missing."""
    path = folder / f"{design}_held_out.npz"
    if not path.is_file():
        runs, seed = dataset.RUNS["held_out"], dataset.SEEDS["held_out"]
        dataset.generate(design, "held_out", runs, seed).save(path)
    return dataset.load_samples(path)


def score(res, normal: np.ndarray, vectors: np.ndarray, shapes=None) -> dict:
    """Median relative error, detection and (for ``auto``) coverage of one estimate;
    with ``shapes`` (the samples' object shapes), the median per shape too."""
    N = len(normal)
    truth = vectors.reshape(N, -1)
    size = np.linalg.norm(truth, axis=1)
    keep = size > THRESHOLD
    rel = np.linalg.norm(res.vectors.reshape(N, -1) - truth, axis=1)[keep] / size[keep]
    true_on = normal > THRESHOLD
    details = res.details
    prob = getattr(details, "probability", None)
    on = prob > 0.5 if prob is not None else res.forces > THRESHOLD
    out = {"median": float(np.median(rel)), "detection": float(np.mean(on == true_on))}
    if shapes is not None:
        kept = np.asarray(shapes)[keep]
        out["by_shape"] = {
            sh: (int((kept == sh).sum()), float(np.median(rel[kept == sh])))
            for sh in dataset.SHAPE_SHARES
            if (kept == sh).any()
        }
    if prob is not None:
        lo, hi = details.interval[..., 0], details.interval[..., 1]
        cov = (normal >= lo - 1e-9) & (normal <= hi + 1e-9)
        out["coverage"] = float(cov.mean())
        out["coverage_touching"] = float(cov[true_on].mean())
    return out


def grasps(folder: Path, every: int) -> list[tuple]:
    rows = []
    for design in dataset.DESIGNS:
        s = held_out(folder, design)
        idx = np.arange(0, s.size, every)
        fg = s.finger()
        for label, kw in SPECS.items():
            params = s.parameters()
            est = hm.ContactEstimator(fg, params.ligament(), params.r, **kw)
            est.estimate(s.q[:5], s.f[:5], s.g[:5])  # compiled kernels built, priors read
            t0 = time.perf_counter()
            res = est.estimate(s.q[idx], s.f[idx], s.g[idx])
            rate = len(idx) / (time.perf_counter() - t0)
            m = score(res, s.normal[idx], s.vectors[idx], s.shape[idx])
            rows.append((design, label, len(idx), m, rate))
    return rows


def fig4() -> list[tuple]:
    from handmodel.paper.fig4 import Fig4Setup
    from handmodel.sim import Loads, QuasiStaticSolver

    setup = Fig4Setup()
    fg = setup.finger()
    lig = setup.ligament()
    r = np.full(fg.n, setup.r)
    F, f = np.meshgrid(setup.forces, setup.tendon, indexing="ij")
    F, f = F.ravel(), f.ravel()
    normal = np.zeros((3 * len(F), 3))
    for j in range(3):
        normal[j * len(F) : (j + 1) * len(F), j] = F
    f = np.tile(f, 3)
    eq = QuasiStaticSolver(fg, lig, r).equilibrium(f, Loads.from_contact_forces(fg, normal))
    keep = eq.converged & eq.interior
    rows = []
    for label, kw in (
        ("paper", {"method": "paper"}),
        ("auto", {"method": "auto"}),
        ("auto, noise 1e-6", {"method": "auto", "torque_noise": 1e-6}),
    ):
        res = hm.ContactEstimator(fg, lig, r, **kw).estimate(eq.q[keep], f[keep])
        vec = res.vectors.reshape(int(keep.sum()), -1)
        truth = (normal[keep, :, None] * res.directions).reshape(int(keep.sum()), -1)
        err = np.linalg.norm(vec - truth, axis=1) / np.linalg.norm(truth, axis=1)
        rows.append((label, int(keep.sum()), float(np.median(err)), float(err.max())))
    return rows


def goals(rows: list[tuple]) -> None:
    """Per design: ``auto``'s median error over ``paper``'s (goal <= 0.5), detection
    (goal >= 0.95), 90 % coverage (goal 0.85-0.95), met or not; then the median error per
    object shape."""
    table = {(d, label): m for d, label, _, m, _ in rows}
    print("\nGoals on held-out grasps (auto): error / paper <= 0.5, detection >= 0.95, ")
    print("coverage 0.85-0.95")
    print(f"{'design':14s} {'auto/paper':>10s} {'detect':>7s} {'cover90':>8s}  met")
    for design in dict.fromkeys(d for d, *_ in rows):
        a, p = table[(design, "auto")], table[(design, "paper")]
        ratio = a["median"] / p["median"]
        met = [ratio <= 0.5, a["detection"] >= 0.95, 0.85 <= a["coverage"] <= 0.95]
        flags = "/".join("yes" if ok else "no" for ok in met)
        print(f"{design:14s} {ratio:10.2f} {a['detection']:7.3f} {a['coverage']:8.3f}  {flags}")
    print("\nMedian relative error (21) per object shape: paper, auto (N)")
    print(f"{'design':14s} " + " ".join(f"{sh:>22s}" for sh in dataset.SHAPE_SHARES))
    for design in dict.fromkeys(d for d, *_ in rows):
        a, p = table[(design, "auto")], table[(design, "paper")]
        cells = []
        for sh in dataset.SHAPE_SHARES:
            if sh in a.get("by_shape", {}):
                n, med = a["by_shape"][sh]
                cells.append(f"{p['by_shape'][sh][1]:6.3f} {med:6.3f} ({n:5d})")
            else:
                cells.append(f"{'-':>22s}")
        print(f"{design:14s} " + " ".join(f"{c:>22s}" for c in cells))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--every", type=int, default=1, help="use every k-th held-out sample")
    args = ap.parse_args(argv)
    print("Held-out MuJoCo grasps")
    head = f"{'design':14s} {'estimator':26s} {'N':>5s} {'median rel':>10s} {'detect':>7s} "
    print(head + f"{'cover90':>8s} {'(touching)':>10s} {'samples/s':>10s}")
    rows = grasps(args.data, args.every)
    for design, label, N, m, rate in rows:
        cov = " " * 19
        if "coverage" in m:
            cov = f"{m['coverage']:8.3f} {m['coverage_touching']:10.3f}"
        print(
            f"{design:14s} {label:26s} {N:5d} {m['median']:10.3f} {m['detection']:7.3f} "
            f"{cov} {rate:10.0f}"
        )
    goals(rows)
    print("\nFig. 4 setup, H1*/H2* hold (gamma = 0, M = 0): relative error (21)")
    print(f"{'estimator':18s} {'cases':>6s} {'median':>10s} {'max':>10s}")
    for label, N, med, worst in fig4():
        print(f"{label:18s} {N:6d} {med:10.2e} {worst:10.2e}")
    print(f"\nrerun: {sys.executable} benchmarks/bench_auto.py --data {args.data}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
