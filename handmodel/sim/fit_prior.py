"""Fit the ``"auto"`` estimator's prior (:class:`~handmodel.estimation.prior.ContactPrior`)
to simulated grasps (:class:`~handmodel.sim.dataset.GraspSamples`).

**Validation protocol.** Every choice of the model is made on a *validation* split
carved out of the training samples by run (:func:`validation_split`: about 20 % of the
training runs, whole runs, so no grasp has samples on both sides); the held-out split
(:mod:`handmodel.sim.dataset`) is never used to choose anything and is evaluated once,
at the end (``benchmarks/bench_auto.py``). The choices: the number of candidate
positions and ratios and of joint candidates per touching subset
(``benchmarks/validate_auto.py`` compares them on the validation split), the posture
bins (:func:`fit_binned`), the point estimate, and the torque noise (calibrated by
:func:`fit_prior` on the validation split).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ..estimation.estimator import ContactEstimator
from ..estimation.posterior import TorqueNoise, contact_posterior
from ..estimation.prior import CONTACT_THRESHOLD, ContactPrior
from ..estimation.prior_bins import binned_posterior
from ..estimation.relaxed import phalanx_surfaces, surface_columns
from ..exceptions import ParameterError

__all__ = [
    "BINS",
    "JOINT",
    "LOCATIONS",
    "NOISE_SCALES",
    "NOISE_WEIGHTS",
    "POINT",
    "RATIOS",
    "calibrate_noise",
    "fit_binned",
    "fit_prior",
    "fit_structure",
    "radius_split",
    "validation_split",
]

#: Candidate positions per phalanx of the shipped priors (chosen on the validation split).
LOCATIONS = 2
#: Candidate tangential-to-normal ratios per phalanx of the shipped priors (the same).
RATIOS = 2
#: The torque noise's scale mixture of the shipped priors (the same).
NOISE_SCALES = (1.0,)
NOISE_WEIGHTS = (1.0,)
#: Force scales per touching subset in the shipped priors (the same).
BY_SUBSET = False
#: Joint candidates per touching subset of the shipped priors, per design (the same;
#: 0: none, the per-phalanx grids only).
JOINT = {"softhand": 32, "softhand_long": 16, "openhand": 8}
#: The point estimate of the shipped priors, per design (the same; :attr:`ContactPrior.point`).
POINT = {"softhand": "geomedian", "softhand_long": "relative", "openhand": "median"}
#: Posture bins of the shipped priors, per design (the same; 1: one prior whatever the
#: posture; :func:`fit_binned`).
BINS = {"softhand": 1, "softhand_long": 1, "openhand": 1}


def validation_split(samples, fraction: float = 0.2, seed: int = 0):
    """``(fit, validation)``: the samples of a random ``fraction`` of the runs
    (:attr:`GraspSamples.run`, at least one run each side) held out for validation.

    Raises:
        ParameterError: ``fraction`` outside (0, 1), or fewer than 2 runs.
    """
    if not (0 < fraction < 1):
        raise ParameterError(f"validation fraction must be in (0, 1), got {fraction}")
    runs = np.unique(samples.run)
    if len(runs) < 2:
        raise ParameterError(
            f"a validation split needs at least 2 runs; the samples have {len(runs)}: "
            "generate more runs (handmodel.sim.dataset.generate)"
        )
    count = min(len(runs) - 1, max(1, round(fraction * len(runs))))
    held = np.random.default_rng(seed).permutation(runs)[:count]
    val = np.isin(samples.run, held)
    return _take(samples, ~val, "fit"), _take(samples, val, "validation")


#: Radius bands [m] of :func:`radius_split`'s validation runs: two bands of training
#: radii with training radii on both sides, as the held-out band is.
RADIUS_BANDS = ((0.014, 0.017), (0.027, 0.030))


def radius_split(samples, bands=RADIUS_BANDS):
    """``(fit, validation)``: the samples of the runs whose object's radius (its half width
    along x, for a box) lies in one of ``bands`` (``(lo, hi)`` [m]) held out for
    validation: a validation split that, as the held-out split does, asks for objects of
    sizes the fit never saw. The runs' objects
    are redrawn (:func:`handmodel.sim.dataset.draw_objects`, the split's seed), so the
    samples must be those :mod:`handmodel.sim.dataset` generates.

    Raises:
        ParameterError: No run, or every run, in the bands.
    """
    from .dataset import SEEDS, draw_objects

    base = samples.split.split("/")[0]
    drawn = draw_objects(base, int(samples.run.max()) + 1, SEEDS[base], samples.design)
    radii = np.array([o.extent((1.0, 0.0)) for o, _ in drawn])  # half width along x
    r = radii[samples.run]
    val = np.zeros(samples.size, bool)
    for lo, hi in bands:
        val |= (r >= lo) & (r < hi)
    if not val.any() or val.all():
        raise ParameterError(
            f"radius_split: {int(val.sum())} of {samples.size} samples in the bands {bands}; "
            "choose bands inside the samples' radii"
        )
    return _take(samples, ~val, "fit"), _take(samples, val, "validation")


def _take(samples, keep: np.ndarray, split: str):
    from .dataset import _ARRAYS

    return replace(
        samples,
        split=f"{samples.split}/{split}",
        **{k: getattr(samples, k)[keep] for k in _ARRAYS},
    )


def fit_structure(
    samples,
    *,
    locations: int = LOCATIONS,
    ratios: int = RATIOS,
    pseudo_count: float = 0.5,
    noise_std: float = 1e-3,
    by_subset: bool = BY_SUBSET,
    joint: int = 0,
) -> ContactPrior:
    """Every part of the prior but the noise, from the samples' frequencies.

    * subsets: their frequencies (a phalanx touches above :data:`CONTACT_THRESHOLD`),
      plus ``pseudo_count`` for every subset of at most 3 phalanges;
    * positions: per phalanx, ``locations`` candidates: the paper's point ``u*``
      (H1*) and ``locations - 1`` centres of the contacts' positions (one-dimensional
      k-means with ``u*`` a fixed centre), each weighed by the share of the contacts
      nearest to it (plus ``pseudo_count``);
    * ratios: the same with the contacts' ``t / n`` and 0 (H2*) the fixed centre; the
      free centres settle where the contacts sit, e.g. at the edges ``+/- mu`` of the
      friction cones of the objects;
    * force scales: the half-normal maximum-likelihood scale ``sqrt(mean(n^2))`` over
      each phalanx's contacts; with ``by_subset``, also per touching subset, shrunk
      toward the phalanx's scale as ``pseudo_count * 10`` contacts at that scale would;
    * friction range: that of the simulated objects;
    * with ``joint`` > 0, joint candidates per touching subset
      (:class:`~handmodel.estimation.prior.SubsetCandidates`): the k-means centres of
      the contacts' ``(u_j, t_j / n_j)`` over the subset's phalanges together, the
      paper's point ``(u*, 0)`` a fixed centre, ``joint`` centres in all, each weighed
      by its share of the subset's samples (plus ``pseudo_count``) and with the force
      scales of its own samples (shrunk toward the phalanx's scale as
      ``pseudo_count * 10`` contacts at that scale would).
    """
    if int(locations) < 1 or int(ratios) < 1:
        raise ParameterError(f"locations and ratios must be >= 1, got {locations}, {ratios}")
    on = samples.normal > CONTACT_THRESHOLD
    m = on.shape[1]
    masks = (on * (1 << np.arange(m))).sum(axis=1)
    counts = np.bincount(masks, minlength=2**m).astype(float)
    allowed = np.array([bin(s).count("1") <= 3 for s in range(2**m)])
    subsets = np.where(allowed, counts + pseudo_count, 0.0)
    subsets /= subsets.sum()
    finger = samples.finger()
    anchors = [srf.anchor for srf in phalanx_surfaces(finger)]
    ratio = np.where(on, samples.tangential / np.where(on, samples.normal, 1.0), np.nan)
    loc, lw = np.zeros((m, int(locations))), np.zeros((m, int(locations)))
    grid, rw = np.zeros((m, int(ratios))), np.zeros((m, int(ratios)))
    for j in range(m):
        loc[j], lw[j] = _centres(
            samples.location[on[:, j], j], anchors[j], locations, pseudo_count
        )
        grid[j], rw[j] = _centres(ratio[on[:, j], j], 0.0, ratios, pseudo_count)
    loc = np.clip(loc, 0.0, 1.0)
    scale = np.array(
        [
            math.sqrt(float(np.mean(samples.normal[on[:, j], j] ** 2))) if on[:, j].any() else 1.0
            for j in range(m)
        ]
    )
    fr = (float(np.min(samples.friction)), float(np.max(samples.friction)))
    source = (
        f"fitted on {samples.size} simulated {samples.design} samples ({samples.split}): "
        f"MuJoCo gripper grasps, friction {fr[0]:.2f}-{fr[1]:.2f}"
    )
    lengths = tuple(float(p.length) for p in finger.phalanx_info)
    sfs = None
    if by_subset:
        sfs = np.tile(scale, (2**m, 1))
        c = 10.0 * pseudo_count
        for mask in range(2**m):
            rows = masks == mask
            for j in range(m):
                if mask >> j & 1:
                    n2 = samples.normal[rows, j] ** 2
                    sfs[mask, j] = math.sqrt((n2.sum() + c * scale[j] ** 2) / (len(n2) + c))
    cands = None
    if joint:
        features = np.stack([np.nan_to_num(samples.location, nan=0.5), ratio], axis=-1)
        cands = _joint(features, samples.normal, masks, anchors, scale, int(joint), pseudo_count)
    return ContactPrior(
        subsets,
        loc,
        lw,
        grid,
        rw,
        scale,
        noise_std,
        fr,
        source,
        lengths,
        (1.0,),
        (1.0,),
        sfs,
        cands,
    )


def fit_binned(samples, bins: int = 1, *, seed: int = 0, **options) -> ContactPrior:
    """:func:`fit_structure` (with ``options``) on every sample, and with ``bins`` > 1 also
    per posture bin (:class:`~handmodel.estimation.prior_bins.PostureBins`): the
    postures standardised by their mean and standard deviation per coordinate, the bins
    the k-means cells of ``bins`` centres (the mean posture a fixed one;
    :func:`~handmodel.sim._clusters.kmeans_fixed`, seeded by ``seed``), each bin's prior
    fitted on its own samples (a centre left without samples is dropped).

    Raises:
        ParameterError: ``bins`` < 1.
    """
    from ..estimation.prior_bins import PostureBins
    from ._clusters import kmeans_fixed

    if isinstance(bins, bool) or int(bins) < 1:
        raise ParameterError(f"bins must be >= 1 (1: no posture bins), got {bins}")
    pooled = fit_structure(samples, **options)
    if int(bins) == 1:
        return pooled
    mean, scale = samples.q.mean(axis=0), samples.q.std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    z = (samples.q - mean) / scale
    centres, labels = kmeans_fixed(z, np.zeros(z.shape[1]), int(bins), seed=seed)
    used = np.bincount(labels, minlength=len(centres)) > 0  # the fixed centre may be empty
    centres = centres[used]
    labels = ((z[:, None, :] - centres[None]) ** 2).sum(axis=-1).argmin(axis=1)
    priors = tuple(
        fit_structure(_take(samples, labels == b, f"bin {b}"), **options)
        for b in range(len(centres))
    )
    return replace(pooled, bins=PostureBins(centres, mean, scale, priors))


def _joint(features, normal, masks, anchors, scale, count: int, pseudo_count: float):
    """The :class:`SubsetCandidates` of every touching subset with samples
    (:func:`fit_structure`); ``features`` (N, m, 2): each contact's ``(u, t / n)``."""
    from ..estimation.prior import SubsetCandidates
    from ._clusters import kmeans_fixed

    m = features.shape[1]
    c = 10.0 * pseudo_count
    out = []
    for mask in range(1, 2**m):
        members = [j for j in range(m) if mask >> j & 1]
        rows = masks == mask
        if len(members) > 3 or not rows.any():
            continue
        pts = features[rows][:, members, :].reshape(int(rows.sum()), -1)
        fixed = np.ravel([[anchors[j], 0.0] for j in members])
        centres, labels = kmeans_fixed(pts, fixed, count, seed=mask)
        K, k = len(centres), len(members)
        counts = np.bincount(labels, minlength=K) + pseudo_count
        n2 = normal[rows][:, members] ** 2
        fs = np.empty((K, k))
        for i in range(K):
            mine = n2[labels == i]
            if len(mine) + c > 0:
                fs[i] = np.sqrt((mine.sum(axis=0) + c * scale[members] ** 2) / (len(mine) + c))
            else:  # a candidate without samples: the phalanges' own scales
                fs[i] = scale[members]
        centres = centres.reshape(K, k, 2)
        out.append(
            SubsetCandidates(
                mask,
                np.clip(centres[..., 0], 0.0, 1.0),
                centres[..., 1],
                counts / counts.sum(),
                fs,
            )
        )
    return tuple(out)


def calibrate_noise(
    prior: ContactPrior,
    samples,
    *,
    noise_grid=None,
    size: int = 600,
    level: float = 0.9,
    seed: int = 0,
    scales: tuple[float, ...] = (1.0,),
    weights: tuple[float, ...] = (1.0,),
) -> float:
    """The torque noise [N m] on ``noise_grid`` (default: 15 values from 1e-4 to 1e-2,
    logarithmic) whose ``level`` credible intervals cover the true normal forces of
    ``size`` of ``samples`` (every phalanx) closest to ``level``; the noise a scale
    mixture of ``scales`` and ``weights`` (:class:`TorqueNoise`) around it.

    The noise stands for what the candidates do not explain, so it is calibrated on
    what it is for (the marginal likelihood of the same samples prefers a smaller
    noise and overconfident intervals).
    """
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.permutation(samples.size)[: min(int(size), samples.size)])
    params = samples.parameters()
    finger = samples.finger()
    est = ContactEstimator(finger, params.ligament(), params.r, method="located")
    problem = est.build(samples.q[pick], samples.f[pick], samples.g[pick])
    cols = surface_columns(finger, problem.q, est.surfaces, problem.A)
    grid = np.geomspace(1e-4, 1e-2, 15) if noise_grid is None else np.asarray(noise_grid)
    truth = samples.normal[pick]
    gaps = []
    for std in grid:
        noise = TorqueNoise(float(std), scales, weights)
        post = binned_posterior(
            contact_posterior, cols, problem.tau, problem.q, prior, noise, level=level
        )
        lo, hi = post.interval[..., 0], post.interval[..., 1]
        covered = (truth >= lo - 1e-9) & (truth <= hi + 1e-9)
        gaps.append(abs(float(covered.mean()) - level))
    return float(grid[int(np.argmin(gaps))])


def fit_prior(
    samples,
    *,
    locations: int = LOCATIONS,
    ratios: int = RATIOS,
    pseudo_count: float = 0.5,
    noise_grid=None,
    calibration_size: int = 600,
    validation: float = 0.2,
    level: float = 0.9,
    seed: int = 0,
    noise_scales: tuple[float, ...] = NOISE_SCALES,
    noise_weights: tuple[float, ...] = NOISE_WEIGHTS,
    by_subset: bool = BY_SUBSET,
    joint: int | None = None,
    point: str | None = None,
    bins: int | None = None,
    split: str = "runs",
) -> ContactPrior:
    """Fit a prior to simulated grasps (:class:`handmodel.sim.dataset.GraspSamples`).

    The validation protocol (module docstring): the runs are split
    (:func:`validation_split`, ``validation`` of them held out); the structure
    (:func:`fit_structure`: subsets, ``locations`` positions and ``ratios`` ratios per
    phalanx, force scales, ``by_subset`` or not, ``joint`` candidates per touching
    subset, by default :data:`JOINT` of the samples' design) is fitted on the rest, and
    the torque noise calibrated on ``calibration_size`` validation samples
    (:func:`calibrate_noise`: the coverage of the ``level`` credible intervals closest
    to ``level``; the noise a scale mixture of ``noise_scales`` and ``noise_weights``).
    The returned prior has the structure refitted on every sample with that noise, and
    the point estimate ``point`` (by default :data:`POINT` of the samples' design), and
    ``bins`` posture bins (:func:`fit_binned`; by default :data:`BINS` of the design).
    ``split`` chooses the validation split: ``"runs"`` (:func:`validation_split`, a
    ``validation`` fraction of random runs, the shipped priors') or ``"radii"``
    (:func:`radius_split`).

    Raises:
        ParameterError: An unknown ``split``.
    """
    if split not in ("runs", "radii"):
        raise ParameterError(f"split must be 'runs' or 'radii', got {split!r}")
    if split == "radii":
        fit, val = radius_split(samples)
    else:
        fit, val = validation_split(samples, validation, seed)
    opts: dict[str, Any] = {
        "locations": locations,
        "ratios": ratios,
        "pseudo_count": pseudo_count,
        "by_subset": by_subset,
        "joint": JOINT.get(samples.design, 0) if joint is None else int(joint),
    }
    bins = BINS.get(samples.design, 1) if bins is None else bins
    noise = calibrate_noise(
        fit_binned(fit, bins, seed=seed, **opts),
        val,
        noise_grid=noise_grid,
        size=calibration_size,
        level=level,
        seed=seed,
        scales=noise_scales,
        weights=noise_weights,
    )
    prior = fit_binned(samples, bins, seed=seed, noise_std=noise, **opts)
    return replace(
        prior,
        noise_scales=tuple(noise_scales),
        noise_weights=tuple(noise_weights),
        point=POINT.get(samples.design, "mean") if point is None else point,
    )


def _centres(values: np.ndarray, centre: float, count: int, pseudo_count: float):
    """``count`` candidates: ``centre`` and ``count - 1`` k-means centres of the values
    (started at their quantiles), sorted; their weights the share of values nearest to
    each (plus ``pseudo_count``)."""
    v = np.sort(values[np.isfinite(values)])
    count = int(count)
    free = np.quantile(v, (np.arange(count - 1) + 0.5) / max(count - 1, 1)) if len(v) else []
    free = np.asarray(free, float)
    if len(v) == 0:
        free = np.full(count - 1, centre)
    for _ in range(50):
        points = np.concatenate([[centre], free])
        near = np.abs(v[:, None] - points[None, :]).argmin(axis=1)
        new = np.array(
            [
                v[near == i + 1].mean() if np.any(near == i + 1) else free[i]
                for i in range(len(free))
            ]
        )
        if np.allclose(new, free):
            break
        free = new
    points = np.concatenate([[centre], free])
    near = np.abs(v[:, None] - points[None, :]).argmin(axis=1) if len(v) else np.zeros(0, int)
    w = np.bincount(near, minlength=count) + pseudo_count
    order = np.argsort(points, kind="stable")
    return points[order], (w / w.sum())[order]
