"""How low can any estimator from (q, f) go on the simulated grasps? Bounds for ``"auto"``.

Goal 3 of ``"auto"`` asks, on held-out grasps, for a median relative error (21) at most
half the paper estimator's. This script says how much of that is reachable from the
data the estimators see (posture ``q`` and tendon force ``f``, through the torques
``tau``), by estimators that know more than any real one can:

* **empirical Bayes** (``empirical``): the posterior of :mod:`handmodel.estimation.posterior`
  with the *empirical* distribution of the reference samples' explanations as the
  prior: every reference sample's own touching subset, positions ``u`` and ratios
  ``t / n`` a joint candidate (up to ``--cap`` per subset, equal weights), the subsets at
  their reference frequencies, the normal forces half-normal at each phalanx's
  reference scale, relative to the tendon force or not (``/f``: the prior's forces and
  the noise proportional to ``f``, by estimating ``tau / f`` and scaling back), and the
  torque noise the best of a grid on the scored samples themselves (an optimistic choice:
  a bound). Nothing is lost to clustering the candidates, but nothing is smoothed
  either: on objects unlike the reference ones it can do worse than a fitted prior, so
  it is the Bayes error under the reference distribution, a bound only where the
  scored samples follow it.
* **nearest neighbours** (``knn``): a model-free estimate: the reference samples nearest
  in standardised posture and torque direction, their force vectors scaled to the
  torque's size (``|tau| / |tau_i|``), reduced to the point of least relative error
  among them; ``k`` the best of a grid on the scored samples (optimistic again).
* **oracles**, the posterior of the empirical prior told, sample by sample, the true
  touching subset; that and the true positions; that and the true ratios; all three
  (only the normal forces left to find, and the noise).

Each with the point estimates ``mean``, ``geomedian`` and ``relative`` (the estimate of
least expected relative error: :mod:`handmodel.estimation._point`). References on the
same samples: ``paper`` and the shipped-style ``auto`` (on the validation split, a prior
fitted on the reference samples with :func:`handmodel.sim.fit_prior.fit_prior`'s
settings; on the held-out split, the shipped prior).

**Splits.** ``--split validation`` (the default, for choices): the reference samples
are the training runs outside the validation split, the scored ones the validation
runs (:func:`handmodel.sim.fit_prior.validation_split`). ``--split held_out`` (to report
once): reference all training runs, scored the held-out split.

    .venv/bin/python benchmarks/bound_auto.py [--data out/dataset] [--split validation]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation._point import point_estimate
from handmodel.estimation.posterior import TorqueNoise
from handmodel.estimation.posterior_compiled import compiled_posterior
from handmodel.estimation.prior import (
    CONTACT_THRESHOLD,
    ContactPrior,
    SubsetCandidates,
    bundled_prior,
)
from handmodel.estimation.relaxed import surface_columns
from handmodel.sim import dataset
from handmodel.sim.fit_prior import fit_prior, validation_split

P = softhand.DEFAULTS
POINTS = ("mean", "geomedian", "relative")
NOISE_GRID = (1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3)
RELATIVE_NOISE_GRID = (2e-5, 4e-5, 8e-5, 1.6e-4, 3.2e-4)  # [N m per N of tendon force]
K_GRID = (5, 10, 20, 40)


@dataclasses.dataclass
class Scored:
    """The scored samples: their columns, torques and truth."""

    samples: dataset.GraspSamples
    cols: object
    tau: np.ndarray

    @property
    def truth(self) -> np.ndarray:
        return self.samples.vectors.reshape(self.samples.size, -1)


def _setup(samples) -> Scored:
    fg = samples.finger()
    est = hm.ContactEstimator(fg, P.ligament(), P.r, method="located")
    problem = est.build(samples.q, samples.f, samples.g)
    cols = surface_columns(fg, problem.q, est.surfaces, problem.A)
    return Scored(samples, cols, problem.tau)


def _rows(cols, idx):
    N = len(cols.Na)
    return dataclasses.replace(
        cols,
        **{
            k: getattr(cols, k)[idx]
            for k in ("Na", "Nb", "T", "fixed", "a", "b", "normals", "tangents")
            if len(getattr(cols, k)) == N
        },
    )


def median_error(forces, tangential, sc: Scored) -> float:
    """Median relative error (21) of samples with more than 0.05 N in total."""
    vec = forces[..., None] * sc.cols.normals + tangential[..., None] * sc.cols.tangents
    truth = sc.truth
    size = np.linalg.norm(truth, axis=1)
    keep = size > CONTACT_THRESHOLD
    err = np.linalg.norm(vec.reshape(len(truth), -1) - truth, axis=1)
    return float(np.median(err[keep] / size[keep]))


def _masks(samples) -> np.ndarray:
    on = samples.normal > CONTACT_THRESHOLD
    return (on * (1 << np.arange(on.shape[1]))).sum(axis=1)


def empirical_prior(ref, cap: int, relative: bool, seed: int = 0) -> ContactPrior:
    """The reference samples' explanations as joint candidates (module docstring)."""
    rng = np.random.default_rng(seed)
    on = ref.normal > CONTACT_THRESHOLD
    m = on.shape[1]
    masks = _masks(ref)
    normal = ref.normal / ref.f[:, None] if relative else ref.normal
    ratio = np.where(on, ref.tangential / np.where(on, ref.normal, 1.0), 0.0)
    u = np.nan_to_num(ref.location, nan=0.5)
    scale = np.array([np.sqrt(np.mean(normal[on[:, j], j] ** 2)) for j in range(m)])
    counts = np.bincount(masks, minlength=2**m).astype(float)
    allowed = np.array([bin(s).count("1") <= 3 for s in range(2**m)])
    subsets = np.where(allowed, counts + 0.5, 0.0)
    subsets /= subsets.sum()
    joint = []
    for mask in range(1, 2**m):
        rows = np.flatnonzero(masks == mask)
        if not len(rows):
            continue
        rows = rng.permutation(rows)[:cap]
        mem = [j for j in range(m) if mask >> j & 1]
        K = len(rows)
        joint.append(
            SubsetCandidates(
                mask,
                np.clip(u[np.ix_(rows, mem)], 0, 1),
                ratio[np.ix_(rows, mem)],
                np.full(K, 1.0 / K),
                np.tile(scale[mem], (K, 1)),
            )
        )
    base = ContactPrior.uninformative(m)
    return dataclasses.replace(
        base,
        subsets=subsets,
        force_scale=scale,
        joint=tuple(joint),
        source="empirical",
    )


def _posterior(sc: Scored, prior, std: float, relative: bool, points, draws: int):
    """{point: (forces, tangential)} of the posterior, ``/f`` scaled when ``relative``."""
    f = sc.samples.f if relative else np.ones(sc.samples.size)
    tau = sc.tau / f[:, None]
    cols = sc.cols
    out = {}
    for point in points:
        post = compiled_posterior(cols, tau, prior, TorqueNoise(std), draws=draws, point=point)
        out[point] = (post.forces * f[:, None], post.tangential * f[:, None])
    return out


def empirical(sc: Scored, ref, cap: int, draws: int) -> list[tuple]:
    rows = []
    for relative in (False, True):
        prior = empirical_prior(ref, cap, relative)
        grid = RELATIVE_NOISE_GRID if relative else NOISE_GRID
        for point in POINTS:
            best = (np.inf, None)
            for std in grid:
                res = _posterior(sc, prior, std, relative, (point,), draws)[point]
                best = min(best, (median_error(*res, sc), std), key=lambda b: b[0])
            label = f"empirical{' /f' if relative else ''}"
            rows.append((label, point, f"noise {best[1]:.1e}", best[0]))
            print(f"  {label:26s} {point:10s} {rows[-1][2]:>18s} {best[0]:8.3f}", flush=True)
    return rows


def knn(sc: Scored, ref_sc: Scored) -> list[tuple]:
    """Nearest neighbours in standardised (q, tau / |tau|)."""

    def features(s: Scored):
        t = s.tau / np.maximum(np.linalg.norm(s.tau, axis=1, keepdims=True), 1e-12)
        return np.concatenate([s.samples.q, t], axis=1), np.linalg.norm(s.tau, axis=1)

    xr, nr = features(ref_sc)
    xs, ns = features(sc)
    mu, sd = xr.mean(axis=0), xr.std(axis=0) + 1e-12
    tree = cKDTree((xr - mu) / sd)
    ref = ref_sc.samples
    rows = []
    for point in ("geomedian", "relative"):
        best = (np.inf, None)
        for k in K_GRID:
            _, nb = tree.query((xs - mu) / sd, k=k)
            s = (ns[:, None] / np.maximum(nr[nb], 1e-12))[..., None]
            n_d, t_d = ref.normal[nb] * s, ref.tangential[nb] * s  # (N, k, m)
            res = point_estimate(n_d, t_d, point)
            best = min(best, (median_error(*res, sc), k), key=lambda b: b[0])
        rows.append(("nearest neighbours", point, f"k {best[1]}", best[0]))
        print(f"  {'nearest neighbours':26s} {point:10s} {rows[-1][2]:>18s} {best[0]:8.3f}")
    return rows


def oracles(sc: Scored, ref, cap: int, draws: int, std: float) -> list[tuple]:
    """The empirical prior (``/f``) told parts of the truth, sample by sample."""
    s = sc.samples
    on = s.normal > CONTACT_THRESHOLD
    m = on.shape[1]
    masks = _masks(s)
    ratio = np.where(on, s.tangential / np.where(on, s.normal, 1.0), 0.0)
    u = np.where(on, np.nan_to_num(s.location, nan=0.5), 0.5)
    prior = empirical_prior(ref, cap, True)
    f = s.f
    rows = []
    for label, told in (
        ("told the subset", (True, False, False)),
        ("told subset, positions", (True, True, False)),
        ("told subset, ratios", (True, False, True)),
        ("told everything", (True, True, True)),
    ):
        res = {p: (np.zeros(on.shape), np.zeros(on.shape)) for p in POINTS}
        if told == (True, False, False):  # by subset: one prior per true subset
            groups = [np.flatnonzero(masks == mk) for mk in range(2**m)]
        else:
            groups = [[i] for i in range(s.size)]
        for idx in groups:
            if not len(idx):
                continue
            i = idx[0]
            kw = {"subsets": np.eye(2**m)[masks[i]]}
            if told[1] or told[2]:
                mem = [j for j in range(m) if masks[i] >> j & 1]
                cand = next((c for c in prior.joint if c.mask == masks[i]), None)
                if cand is not None and mem:
                    loc = u[i, mem][None] if told[1] else cand.locations
                    rat = ratio[i, mem][None] if told[2] else cand.ratios
                    K = max(len(loc), len(rat))
                    loc, rat = (
                        np.broadcast_to(loc, (K, len(mem))),
                        np.broadcast_to(rat, (K, len(mem))),
                    )
                    kw["joint"] = (
                        SubsetCandidates(
                            int(masks[i]),
                            loc,
                            rat,
                            np.full(K, 1.0 / K),
                            np.tile(prior.force_scale[mem], (K, 1)),
                        ),
                    )
            one = Scored(s, _rows(sc.cols, idx), sc.tau[idx])
            one_prior = dataclasses.replace(prior, **kw)
            for point in POINTS:
                post = compiled_posterior(
                    one.cols,
                    one.tau / f[idx, None],
                    one_prior,
                    TorqueNoise(std),
                    draws=draws,
                    point=point,
                )
                res[point][0][idx] = post.forces * f[idx, None]
                res[point][1][idx] = post.tangential * f[idx, None]
        for point in POINTS:
            rows.append((label, point, f"noise {std:.1e}", median_error(*res[point], sc)))
            print(f"  {label:26s} {point:10s} {rows[-1][2]:>18s} {rows[-1][3]:8.3f}", flush=True)
    return rows


def references(sc: Scored, ref, fitted) -> list[tuple]:
    s = sc.samples
    rows = []
    fg = s.finger()
    for label, kw in (
        ("paper", {"method": "paper"}),
        ("auto (fitted prior)", {"method": "auto", "prior": fitted}),
    ):
        res = hm.ContactEstimator(fg, P.ligament(), P.r, **kw).estimate(s.q, s.f, s.g)
        truth = sc.truth
        size = np.linalg.norm(truth, axis=1)
        keep = size > CONTACT_THRESHOLD
        err = np.linalg.norm(res.vectors.reshape(len(truth), -1) - truth, axis=1)
        rows.append(
            (
                label,
                (kw.get("prior") and fitted.point) or "-",
                "",
                float(np.median(err[keep] / size[keep])),
            )
        )
        print(f"  {label:26s} {rows[-1][1]:10s} {'':>18s} {rows[-1][3]:8.3f}", flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=Path("out/dataset"))
    ap.add_argument("--split", choices=("validation", "held_out"), default="validation")
    ap.add_argument("--every", type=int, default=2, help="score every k-th sample")
    ap.add_argument("--cap", type=int, default=400, help="candidates per subset (empirical)")
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--oracle-every", type=int, default=4, help="oracles on every k-th")
    ap.add_argument("--designs", nargs="*", default=list(dataset.DESIGNS))
    args = ap.parse_args(argv)
    t0 = time.process_time()
    for design in args.designs:
        train = dataset.load_samples(args.data / f"{design}_train.npz")
        if args.split == "validation":
            ref, scored = validation_split(train)
        else:
            ref, scored = train, dataset.load_samples(args.data / f"{design}_held_out.npz")
        scored = _take(scored, np.arange(0, scored.size, args.every))
        sc, ref_sc = _setup(scored), _setup(ref)
        print(f"\n{design}: scored {scored.size} {scored.split} samples, reference {ref.size}")
        print(f"  {'estimator':26s} {'point':10s} {'chosen on scored':>18s} {'median':>8s}")
        if args.split == "validation":
            fitted = fit_prior(ref)  # the shipped settings, fitted on the reference runs
        else:
            fitted = bundled_prior(design)  # the shipped prior
        rows = references(sc, ref, fitted)
        rows += empirical(sc, ref, args.cap, args.draws)
        rows += knn(sc, ref_sc)
        best_noise = float(next(r for r in rows if r[0] == "empirical /f")[2].split()[-1])
        sub = _take(scored, np.arange(0, scored.size, args.oracle_every))
        rows += oracles(_setup(sub), ref, args.cap, args.draws, best_noise)
        paper = rows[0][3]
        low = min(r[3] for r in rows if r[0].startswith(("empirical", "nearest")))
        print(f"  lowest without an oracle: {low:.3f} = {low / paper:.2f}x paper ({paper:.3f})")
    print(f"\nCPU {time.process_time() - t0:.0f} s")
    print(
        f"rerun: {sys.executable} benchmarks/bound_auto.py --data {args.data} --split {args.split}"
    )
    return 0


def _take(samples, idx):
    from handmodel.sim.dataset import _ARRAYS

    return dataclasses.replace(samples, **{k: getattr(samples, k)[idx] for k in _ARRAYS})


if __name__ == "__main__":
    raise SystemExit(main())
