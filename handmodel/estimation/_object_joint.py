"""The joint posterior of one sample: every finger's candidates, the object's balance.

Private to :mod:`handmodel.estimation.object_posterior` (its docstring states the
model). Per finger, the candidates are the most probable contact explanations of the
finger's own posterior (:mod:`handmodel.estimation.posterior`), each with its log
weight, and the untruncated Gaussian ``N(m_h, P_h)`` of its touching phalanges' normal
forces. A joint explanation takes one candidate per finger; the balance rows are then
linear in the forces, ``B_h n = b``, and condition the Gaussian exactly (a Kalman
update).
"""

from __future__ import annotations

import itertools
import zlib
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from ._orthant import log_orthant
from .held_object import object_rows
from .posterior import _SWEEPS, _fit_mixture, _truncated_normal


@dataclass(frozen=True)
class Candidates:
    """The ``K`` most probable explanations of one finger at one sample (m phalanges).

    Attributes:
        log_weight: (K,) log posterior weight (unnormalised) of the finger alone.
        log_orthant: (K,) its ``log P(n >= 0)`` under ``N(mean, cov)``.
        mean: (K, m) untruncated posterior mean normal force (0 off the subset) [N].
        cov: (K, m, m) its covariance (0 off the subset) [N^2].
        touching: (K, m) which phalanges touch.
        ratio: (K, m) tangential-to-normal ratio of each touching phalanx [-].
        direction: (K, m, 3) force on the object per newton of normal force.
        point: (K, m, 3) its point of application, base frame [m].
        u: (K, m) position on the palmar segment (NaN off the subset).
        tangent: (K, m, 3) unit tangent of each segment (base frame).
        segment: (K, m, 3) each segment's end minus its start [m].
        mass: Posterior mass of the finger's own posterior the K candidates hold.
    """

    log_weight: np.ndarray
    log_orthant: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    touching: np.ndarray
    ratio: np.ndarray
    direction: np.ndarray
    point: np.ndarray
    u: np.ndarray
    tangent: np.ndarray
    segment: np.ndarray
    mass: float


def candidates(cols, i: int, tau: np.ndarray, prior, noise, K: int) -> Candidates:
    """The ``K`` most probable explanations of sample ``i`` of one finger."""
    fits = _fit_mixture(cols, slice(i, i + 1), tau[i : i + 1], prior, noise)
    lw = np.concatenate([f.log_weight[0] for f in fits])
    which = np.concatenate([np.full(len(f.log_weight[0]), j) for j, f in enumerate(fits)])
    local = np.concatenate([np.arange(len(f.log_weight[0])) for f in fits])
    K = min(K, int(np.isfinite(lw).sum()))
    top = np.argsort(-lw, kind="stable")[:K]
    m = prior.phalanges
    mean, cov = np.zeros((K, m)), np.zeros((K, m, m))
    touching = np.zeros((K, m), bool)
    ratio, u = np.zeros((K, m)), np.full((K, m), np.nan)
    orth = np.zeros(K)
    for c, t in enumerate(top):
        f, h = fits[which[t]], local[t]
        g = f.group
        mem = g.members[h]
        if g.k:
            mean[c, mem] = f.mean[0, h]
            cov[c, mem[:, None], mem[None, :]] = f.cov[0, h]
            orth[c] = log_orthant(f.mean[0, h][None], f.cov[0, h][None])[0]
        touching[c, mem] = True
        ratio[c, mem] = g.gamma[h]
        u[c, mem] = g.u[h]
    direction = cols.normals[i][None] + ratio[..., None] * cols.tangents[i][None]
    uu = np.nan_to_num(u)[..., None]
    point = cols.a[i][None] + uu * (cols.b[i] - cols.a[i])[None]
    mass = float(np.exp(logsumexp(lw[top]) - logsumexp(lw)))
    tangent = np.broadcast_to(cols.tangents[i], (K, m, 3))
    segment = np.broadcast_to(cols.b[i] - cols.a[i], (K, m, 3))
    return Candidates(
        lw[top], orth, mean, cov, touching, ratio, direction, point, u, tangent, segment, mass
    )


def balance_rows(
    point, direction, tangent, segment, touching, mean, center, weight,
    plane_normal, moments, ratio_std, location_std,
):  # fmt: skip
    """The balance rows of J joint explanations and the candidates' own error.

    Args: (J, m, 3) points, directions, unit tangents and segments (end - start) of
    every phalanx, (J, m) touching and mean normal forces [N], (3,) centre [m] and
    weight [N], the plane, the moment rows, the ratio and position deviations.

    Returns:
        ``B`` (J, r, m), ``b`` (J, r) (:func:`~.held_object.object_rows`, the columns
        off the subset zero) and the (J, r, r) covariance of ``B n`` from the ratios
        and positions off the candidates' by ``ratio_std`` and ``location_std``: to
        first order (exactly, both enter linearly) a ratio off by ``e`` adds ``e n_k``
        tangential newtons at ``p_k``, a position off by ``e`` moves ``p_k`` by
        ``e (b_k - a_k)`` (a moment only), at the forces ``mean``.
    """
    J = len(point)
    cj = np.broadcast_to(center, (J, 3))
    zero = np.zeros((J, 3))
    B, b, _ = object_rows(
        point, direction, cj, np.broadcast_to(weight, (J, 3)), plane_normal, moments
    )
    B = B * touching[:, None, :]  # the forces off the subset are 0
    Bt = object_rows(point, tangent, cj, zero, plane_normal, moments)[0]
    Bu = object_rows(cj[:, None, :] + segment, direction, cj, zero, plane_normal, moments)[0]
    Bu[:, : (3 if plane_normal is None else 2)] = 0.0  # a moved point: moments only
    load = (mean * touching) ** 2  # (J, m) [N^2]
    model = np.einsum("jrm,jm,jsm->jrs", Bt, ratio_std**2 * load, Bt) + np.einsum(
        "jrm,jm,jsm->jrs", Bu, location_std**2 * load, Bu
    )
    return B, b, model


@dataclass(frozen=True)
class JointPosterior:
    """One sample's joint posterior (m phalanges over all fingers, r balance rows)."""

    forces: np.ndarray  # (m,) posterior mean normal forces [N]
    tangential: np.ndarray  # (m,) [N]
    location: np.ndarray  # (m,) force-weighted mean u (NaN: never touching)
    probability: np.ndarray  # (m,)
    interval: np.ndarray  # (m, 2) [N]
    residual: np.ndarray  # (r,) posterior mean of B n - b [N], [N m]
    chi2: float  # v^T S^-1 v of the most probable joint explanation
    log_evidence: float
    mass: float  # product of the fingers' candidate masses
    explanations: int  # joint explanations weighed


def joint_posterior(
    cands: list[Candidates],
    center: np.ndarray,
    weight: np.ndarray,
    sigma: np.ndarray,
    plane_normal: np.ndarray | None,
    moments: bool,
    *,
    ratio_std: float,
    location_std: float,
    balance: bool,
    level: float,
    draws: int,
    seed: int,
    key: np.ndarray,
) -> JointPosterior:
    """Weigh every joint explanation (one candidate per finger) and draw its forces.

    ``balance=False`` keeps the fingers independent (the product of their own
    posteriors over the candidates), with the balance still measured (``chi2``,
    ``residual``). ``key``: bytes that seed the draws with ``seed``.
    """
    idx = np.array(list(itertools.product(*[range(len(c.log_weight)) for c in cands])))
    sizes = [c.mean.shape[1] for c in cands]
    off = np.cumsum([0, *sizes])
    J, m = len(idx), int(off[-1])
    mean, cov = np.zeros((J, m)), np.zeros((J, m, m))
    touching, ratio = np.zeros((J, m), bool), np.zeros((J, m))
    direction, point = np.zeros((J, m, 3)), np.zeros((J, m, 3))
    u = np.full((J, m), np.nan)
    tangent, segment = np.zeros((J, m, 3)), np.zeros((J, m, 3))
    lw = np.zeros(J)
    for f, c in enumerate(cands):
        s, h = slice(off[f], off[f + 1]), idx[:, f]
        mean[:, s], cov[:, s, s] = c.mean[h], c.cov[h]
        touching[:, s], ratio[:, s], u[:, s] = c.touching[h], c.ratio[h], c.u[h]
        direction[:, s], point[:, s] = c.direction[h], c.point[h]
        tangent[:, s], segment[:, s] = c.tangent[h], c.segment[h]
        lw += c.log_weight[h] - (c.log_orthant[h] if balance else 0.0)
    B, b, model = balance_rows(
        point, direction, tangent, segment, touching, mean, center, weight,
        plane_normal, moments, ratio_std, location_std,
    )  # fmt: skip
    r = B.shape[1]
    v = b - np.einsum("jrm,jm->jr", B, mean)
    BP = np.einsum("jrm,jmk->jrk", B, cov)
    S = np.einsum("jrk,jsk->jrs", BP, B) + np.diag(sigma**2) + model
    Sinv = np.linalg.inv(S)
    chi2 = np.einsum("jr,jrs,js->j", v, Sinv, v)
    if balance:
        _, logdet = np.linalg.slogdet(S)
        lw += -0.5 * (chi2 + logdet + r * np.log(2 * np.pi))
        gain = np.einsum("jrm,jrs->jms", BP, Sinv)  # P B^T S^-1
        mean = mean + np.einsum("jms,js->jm", gain, v)
        cov = cov - np.einsum("jms,jsk->jmk", gain, BP)
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
        for f, c in enumerate(cands):
            kf = c.touching.sum(axis=1)[idx[:, f]]
            for k in np.unique(kf):
                if k == 0:
                    continue
                sel = np.flatnonzero(kf == k)
                cols = off[f] + np.nonzero(c.touching[idx[sel, f]])[1].reshape(len(sel), k)
                ms = np.take_along_axis(mean[sel], cols, axis=1)
                cs = cov[sel[:, None, None], cols[:, :, None], cols[:, None, :]]
                lw[sel] += log_orthant(ms, cs)
    logz = float(logsumexp(lw))
    w = np.exp(lw - logz)
    probability = np.clip(w @ touching, 0.0, 1.0)
    # draws: a joint explanation by weight, then its truncated Gaussian n >= 0
    rng = np.random.default_rng([seed, zlib.crc32(np.ascontiguousarray(key).tobytes())])
    pick = np.minimum(np.searchsorted(np.cumsum(w), rng.random(draws) * w.sum()), J - 1)
    n = np.zeros((draws, m))
    for h in np.unique(pick):
        d = np.flatnonzero(pick == h)
        mem = np.flatnonzero(touching[h])
        if not len(mem):
            continue
        k = len(mem)
        z = rng.standard_normal((len(d), k))
        ug = 1.0 - rng.random((len(d), _SWEEPS, k))
        ms = np.repeat(mean[h, mem][None], len(d), axis=0)
        cs = np.repeat(cov[h][np.ix_(mem, mem)][None], len(d), axis=0)
        n[np.ix_(d, mem)] = _truncated_normal(ms, cs, z, ug)
    gam, uu = ratio[pick], u[pick]
    total = n.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        location = np.where(total > 0, (n * np.nan_to_num(uu)).sum(axis=0) / total, np.nan)
    residual = (np.einsum("drm,dm->dr", B[pick], n) - b[pick]).mean(axis=0)
    q = [(1 - level) / 2, (1 + level) / 2]
    return JointPosterior(
        forces=n.mean(axis=0),
        tangential=(gam * n).mean(axis=0),
        location=location,
        probability=probability,
        interval=np.quantile(n, q, axis=0).T,
        residual=residual,
        chi2=float(chi2[np.argmax(lw)]),
        log_evidence=logz,
        mass=float(np.prod([c.mass for c in cands])),
        explanations=J,
    )
