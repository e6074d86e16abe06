"""Where the ``"auto"`` estimator's error comes from, on the validation split only.

The validation protocol of :mod:`handmodel.sim.fit_prior` (the held-out split is not
read). A prior is fitted on the other training runs (``--joint K`` candidates per
touching subset, 0: the per-phalanx grids only), its torque noise calibrated on the
validation runs, and the median relative error (21) of the posterior mean measured
again with parts of the truth handed to it, sample by sample:

* the true touching subset (the prior's candidates for the rest);
* that and the true positions ``u``; that and the true ratios ``t / n``;
* the true positions and ratios, with the prior's subsets; everything true.

Then, per true touching subset, the error and the posterior probability of that subset,
and the error and coverage of the 90 % intervals with the torque noise scaled from its
calibrated value.

    .venv/bin/python benchmarks/diagnose_auto.py [--data out/dataset] [--joint 0]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation.posterior import TorqueNoise, contact_posterior
from handmodel.estimation.prior import CONTACT_THRESHOLD
from handmodel.estimation.relaxed import surface_columns
from handmodel.sim import dataset
from handmodel.sim.fit_prior import calibrate_noise, fit_structure, validation_split

P = softhand.DEFAULTS


def _rows(cols, idx):
    """The surface columns of the samples ``idx``."""
    N = len(cols.Na)
    return dataclasses.replace(
        cols,
        **{
            k: getattr(cols, k)[idx]
            for k in ("Na", "Nb", "T", "fixed", "a", "b", "normals", "tangents")
            if len(getattr(cols, k)) == N
        },
    )


def _error(forces, tangential, cols, truth) -> np.ndarray:
    """Relative error (21) of each sample with more than 0.05 N in total (NaN else)."""
    N = len(forces)
    vec = forces[..., None] * cols.normals + tangential[..., None] * cols.tangents
    t = truth.reshape(N, -1)
    size = np.linalg.norm(t, axis=1)
    err = np.linalg.norm(vec.reshape(N, -1) - t, axis=1) / np.where(size > 0, size, 1.0)
    return np.where(size > CONTACT_THRESHOLD, err, np.nan)


def diagnose(train, joint: int, every: int) -> None:
    fit, val = validation_split(train)
    idx = np.arange(0, val.size, every)
    fg = val.finger()
    est = hm.ContactEstimator(fg, P.ligament(), P.r, method="located")
    problem = est.build(val.q[idx], val.f[idx], val.g[idx])
    cols = surface_columns(fg, problem.q, est.surfaces, problem.A)
    prior = fit_structure(fit, joint=joint)
    std = calibrate_noise(prior, val)
    noise = TorqueNoise(std)
    truth = val.vectors[idx]
    on = val.normal[idx] > CONTACT_THRESHOLD
    m = on.shape[1]
    masks = (on * (1 << np.arange(m))).sum(axis=1)
    ratio = np.where(on, val.tangential[idx] / np.where(on, val.normal[idx], 1.0), 0.0)
    u = np.where(on, np.nan_to_num(val.location[idx], nan=0.5), 0.5)
    post = contact_posterior(cols, problem.tau, prior, noise)
    base = _error(post.forces, post.tangential, cols, truth)
    print(f"\n{val.design}: {len(idx)} validation samples, joint {joint}, noise {std:.2e}")
    print(f"  {'told the truth of':44s} {'median rel':>10s}")
    print(f"  {'nothing (the posterior mean)':44s} {np.nanmedian(base):10.3f}")

    def told(subset: bool, where: bool, incline: bool) -> float:
        F, T = np.zeros(on.shape), np.zeros(on.shape)
        for i in range(len(idx)):
            kw = {}
            if subset:
                kw["subsets"] = np.eye(2**m)[masks[i]]
            if where:
                kw["locations"], kw["location_weights"] = u[i][:, None], np.ones((m, 1))
            if incline:
                kw["ratios"], kw["ratio_weights"] = ratio[i][:, None], np.ones((m, 1))
            if where or incline:
                kw["joint"] = None  # the grids, at the truth
            one = _rows(cols, [i])
            p = contact_posterior(one, problem.tau[[i]], dataclasses.replace(prior, **kw), noise)
            F[i], T[i] = p.forces[0], p.tangential[0]
        return float(np.nanmedian(_error(F, T, cols, truth)))

    for label, args in (
        ("the touching subset", (True, False, False)),
        ("the subset and the positions u", (True, True, False)),
        ("the subset and the ratios t/n", (True, False, True)),
        ("the positions and ratios (prior's subsets)", (False, True, True)),
        ("everything", (True, True, True)),
    ):
        print(f"  {label:44s} {told(*args):10.3f}", flush=True)
    print(f"  {'true subset':>12s} {'samples':>8s} {'median rel':>10s} {'P(subset)':>10s}")
    for mask in range(2**m):
        rows = masks == mask
        if rows.any():
            names = "+".join(str(j) for j in range(m) if mask >> j & 1) or "none"
            err = base[rows]
            med = f"{np.nanmedian(err):10.3f}" if np.isfinite(err).any() else f"{'-':>10s}"
            print(f"  {names:>12s} {rows.sum():8d} {med} {post.subsets[rows, mask].mean():10.3f}")
    print(f"  {'noise [N m]':>12s} {'median rel':>10s} {'cover90':>8s}")
    for factor in (1 / 3, 1 / 2, 1, 2):
        p = contact_posterior(cols, problem.tau, prior, TorqueNoise(std * factor))
        lo, hi = p.interval[..., 0], p.interval[..., 1]
        cover = np.mean((val.normal[idx] >= lo - 1e-9) & (val.normal[idx] <= hi + 1e-9))
        err = np.nanmedian(_error(p.forces, p.tangential, cols, truth))
        print(f"  {std * factor:12.2e} {err:10.3f} {cover:8.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--every", type=int, default=2, help="use every k-th validation sample")
    ap.add_argument("--joint", type=int, default=0, help="joint candidates per subset")
    ap.add_argument("--designs", nargs="*", default=list(dataset.DESIGNS))
    args = ap.parse_args(argv)
    for design in args.designs:
        diagnose(dataset.load_samples(args.data / f"{design}_train.npz"), args.joint, args.every)
    print(f"\nrerun: {sys.executable} benchmarks/diagnose_auto.py --data {args.data}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
