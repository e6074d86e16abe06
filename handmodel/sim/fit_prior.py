"""Fit the ``"auto"`` estimator's prior (:class:`~handmodel.estimation.prior.ContactPrior`)
to simulated grasps (:class:`~handmodel.sim.dataset.GraspSamples`)."""

from __future__ import annotations

import math

import numpy as np

from ..designs import softhand
from ..estimation.estimator import ContactEstimator
from ..estimation.posterior import TorqueNoise, contact_posterior
from ..estimation.prior import CONTACT_THRESHOLD, ContactPrior
from ..estimation.relaxed import phalanx_surfaces, surface_columns

__all__ = ["fit_prior"]


def fit_prior(
    samples,
    *,
    pseudo_count: float = 0.5,
    noise_grid=None,
    calibration_size: int = 300,
    level: float = 0.9,
    seed: int = 0,
) -> ContactPrior:
    """Fit a prior to simulated grasps (:class:`handmodel.sim.dataset.GraspSamples`).

    * subsets: their frequencies (a phalanx touches above :data:`CONTACT_THRESHOLD`),
      plus ``pseudo_count`` for every subset of at most 3 phalanges;
    * positions: per phalanx, three candidates: the paper's point ``u*`` (H1*), and the
      mean position of the contacts before it and of those after it; each weighed by
      the fraction of the contacts nearest to it (plus ``pseudo_count``);
    * ratios: the same with the contacts' ``t / n`` around 0 (H2*): the mean negative
      ratio, 0, the mean positive ratio;
    * force scales: the half-normal maximum-likelihood scale ``sqrt(mean(n^2))`` over
      each phalanx's contacts;
    * friction range: that of the simulated objects;
    * torque noise: the value on ``noise_grid`` [N m] (default: 10 values from 3e-4 to
      1e-2, logarithmic) whose ``level`` credible intervals cover the true normal
      forces of ``calibration_size`` training samples (every phalanx) closest to
      ``level`` (the noise stands for what the candidates do not explain, so it is
      calibrated on what it is for; the marginal likelihood of the same samples, which
      ``log_evidence`` gives, prefers a smaller noise and overconfident intervals).
    """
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
    loc, lw, grid, rw = (np.zeros((m, 3)) for _ in range(4))
    for j in range(m):
        loc[j], lw[j] = _around(samples.location[on[:, j], j], anchors[j], pseudo_count)
        grid[j], rw[j] = _around(ratio[on[:, j], j], 0.0, pseudo_count)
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
    base = ContactPrior(
        subsets,
        loc,
        lw,
        grid,
        rw,
        scale,
        1e-3,
        fr,
        source,
    )
    # the noise: the marginal likelihood's maximiser on a grid
    rng = np.random.default_rng(seed)
    pick = rng.permutation(samples.size)[: min(calibration_size, samples.size)]
    params = softhand.DEFAULTS
    est = ContactEstimator(finger, params.ligament(), params.r, method="located")
    problem = est.build(samples.q[pick], samples.f[pick], samples.g[pick])
    cols = surface_columns(finger, problem.q, est.surfaces, problem.A)
    noise_grid = np.geomspace(3e-4, 1e-2, 10) if noise_grid is None else np.asarray(noise_grid)
    truth = samples.normal[pick]
    gaps = []
    for std in noise_grid:
        post = contact_posterior(cols, problem.tau, base, TorqueNoise(float(std)), level=level)
        lo, hi = post.interval[..., 0], post.interval[..., 1]
        covered = (truth >= lo - 1e-9) & (truth <= hi + 1e-9)
        gaps.append(abs(float(covered.mean()) - level))
    best = float(noise_grid[int(np.argmin(gaps))])
    lengths = tuple(float(p.length) for p in finger.phalanx_info)
    return ContactPrior(subsets, loc, lw, grid, rw, scale, best, fr, source, lengths)


def _around(values: np.ndarray, centre: float, pseudo_count: float):
    """Three candidates (the mean of the values below ``centre``, ``centre``, the mean
    of those above) and their weights (the share of values nearest to each)."""
    v = values[np.isfinite(values)]
    below, above = v[v < centre], v[v > centre]
    points = np.array(
        [
            below.mean() if len(below) else centre,
            centre,
            above.mean() if len(above) else centre,
        ]
    )
    nearest = np.abs(v[:, None] - points[None, :]).argmin(axis=1) if len(v) else []
    w = np.bincount(np.asarray(nearest, int), minlength=3) + pseudo_count
    return points, w / w.sum()
