"""A posterior over contact explanations: the ``"auto"`` estimator.

**Model.** A finger's torques ``tau = r f - E(q) - G(q)`` [N m] are explained by a
*contact hypothesis* ``h``: a set ``S`` of touching phalanges and, for each, a
position ``u_j`` on its palmar segment and a tangential-to-normal ratio ``gamma_j``
(candidates and their probabilities from a :class:`~handmodel.estimation.prior.ContactPrior`:
per-phalanx grids, or joint candidates of the touching subset, each with its own force
scales: :mod:`handmodel.estimation._hypotheses`).
Given ``h`` the torques are linear in the normal forces ``n_S``::

    tau = A_h n_S + e,    A_h[:, j] = (1 - u_j) Na_j + u_j Nb_j + gamma_j T_j,
    e ~ sum_c w_c N(0, s_c^2 diag(std^2))                      (noise: TorqueNoise)
    n_j ~ half-normal(force_scale_j | S), independent          (prior: ContactPrior)

``Na, Nb`` the generalised force per newton of a normal force at the segment's ends
and ``T`` of a tangential one (:func:`handmodel.estimation.relaxed.surface_columns`):
the force's line of action crosses the segment at ``u_j`` and it lies inside the
friction cone ``|gamma_j| <= mu``. Forces are those the phalanges exert on the
object; the tangential force is along the segment, toward the tip.

**Marginal likelihood (exact for this model).** With ``D = diag(force_scale^2)``,
``Lambda = D^-1 + A^T Sigma^-1 A``, ``P = Lambda^-1`` and ``m = P A^T Sigma^-1 tau``
(the untruncated posterior of ``n_S``),

    p(tau | h) = 2^k N(tau; 0, Sigma + A D A^T) P(z >= 0),   z ~ N(m, P),

for each noise component ``c`` (``Sigma = s_c^2 diag(std^2)``, weighted by ``w_c``; one
component ``s = 1`` by default: Gaussian noise; several: a scale mixture, heavier
tails than a Gaussian for the modelling error), the Gaussian integral over the
non-negative orthant (:mod:`handmodel.estimation._orthant`:
exact for one or two touching phalanges, Gauss-Legendre quadrature for three). The
posterior weight of ``h`` is that times its prior probability, normalised over every
hypothesis (``log_evidence`` is the normaliser's log: how well the prior explains the
sample at all).

**Outputs.** Per phalanx: the contact probability (the exact posterior mass of the
hypotheses in which it touches), and, from ``draws`` samples of the posterior (a
hypothesis by weight among the ``top`` most probable, then its truncated Gaussian
``n_S >= 0``, exactly by rejection or else by Gibbs sampling), the normal and
tangential forces [N] (posterior mean, or median: ``point``,
:mod:`handmodel.estimation._point`), the force-weighted mean position ``u``, and the
central credible interval of the normal force at ``level``. Monte Carlo error: the
means to about ``std / sqrt(draws)``. The draws of each sample are seeded by ``seed``
and the sample's own torques, so results repeat and do not depend on the batch a
sample is estimated in.

The noise and the prior are both replaceable: pass a :class:`TorqueNoise` and a
:class:`~handmodel.estimation.prior.ContactPrior`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp, ndtr, ndtri

from ..exceptions import ParameterError
from ._hypotheses import Group, groups
from ._orthant import log_orthant, upper_bound
from ._point import check_point, point_estimate
from ._small_spd import spd_inverse
from .prior import ContactPrior
from .relaxed import SurfaceColumns
from .torque_noise import TorqueNoise

__all__ = ["Posterior", "TorqueNoise", "contact_posterior", "log_evidence"]

#: Hypotheses whose weight is below the best one's by more than this (in log) are not
#: refined (their orthant probability is not computed) and get weight 0: each carries
#: less than e^-10 of the best (on the held-out grasps of benchmarks/bench_auto.py,
#: dropping them moves contact probabilities by at most 0.005 and forces by 2 mN
#: against a cut at e^-15).
_PRUNE = 10.0


@dataclass(frozen=True)
class Posterior:
    """The posterior of a batch of N samples of an m-phalanx finger.

    Attributes:
        forces: (N, m) posterior mean normal force of each phalanx on the object [N].
        tangential: (N, m) posterior mean tangential force, along the segment toward
            the tip [N].
        location: (N, m) force-weighted posterior mean position ``u`` on the palmar
            segment (NaN where no draw touches).
        probability: (N, m) posterior probability that each phalanx touches.
        interval: (N, m, 2) central credible interval of the normal force [N].
        level: Its probability (e.g. 0.9).
        subsets: (N, 2^m) posterior probability of each contact subset (bit mask).
        log_evidence: (N,) log marginal likelihood of the torques under the prior.
        moments: (N, m, 3) ``E[n (1 - u)]``, ``E[n u]``, ``E[t]`` [N]: the weights of
            the columns ``Na, Nb, T`` in the posterior mean torque.
        draw_mass: (N,) posterior mass of the hypotheses the draws come from.
        point: The point estimate ``forces`` and ``tangential`` are (``"mean"``,
            ``"median"``, ``"geomedian"``, ``"relative"``: :mod:`handmodel.estimation._point`).
    """

    forces: np.ndarray
    tangential: np.ndarray
    location: np.ndarray
    probability: np.ndarray
    interval: np.ndarray
    level: float
    subsets: np.ndarray
    log_evidence: np.ndarray
    moments: np.ndarray
    draw_mass: np.ndarray
    point: str = "mean"


# ---------------------------------------------------------------------- weights
@dataclass(frozen=True)
class _Fitted:
    """One group's per-sample Gaussian posteriors and log weights."""

    group: Group
    log_weight: np.ndarray  # (Nc, H)
    mean: np.ndarray  # (Nc, H, k)
    cov: np.ndarray  # (Nc, H, k, k)


def _fit_chunk(
    cols: SurfaceColumns, sl: slice, tau, prior: ContactPrior, std, prune: float = _PRUNE
) -> list[_Fitted]:
    tw = tau / std  # (Nc, n)
    n = tau.shape[1]
    const = -0.5 * (n * math.log(2 * math.pi) + 2 * np.sum(np.log(std)) + np.sum(tw * tw, 1))
    Na = cols.Na[sl] / std[None, :, None]
    dN = cols.Nb[sl] / std[None, :, None] - Na
    T = cols.T[sl] / std[None, :, None]
    out = []
    for g in groups(prior):
        H, k = g.members.shape
        if k == 0:
            lw = const[:, None] + g.log_prior[None, :]
            out.append(_Fitted(g, lw, np.zeros((len(tw), H, 0)), np.zeros((len(tw), H, 0, 0))))
            continue
        A = Na[:, :, g.members] + g.u * dN[:, :, g.members] + g.gamma * T[:, :, g.members]
        A = np.moveaxis(A, 1, 2)  # (Nc, H, n, k)
        d = g.scale**2  # (H, k)
        Lam = np.einsum("shik,shil->shkl", A, A)
        Lam = Lam + d[None, :, :, None] ** -1 * np.eye(k)
        b = np.einsum("shik,si->shk", A, tw)
        cov, logdet = spd_inverse(Lam)
        mean = np.einsum("shij,shj->shi", cov, b)
        mean = mean + np.einsum("shij,shj->shi", cov, b - np.einsum("shij,shj->shi", Lam, mean))
        # |tw|^2 - b.mean, written without its cancellation: the ridge residual
        r = tw[:, None, :] - np.einsum("shik,shk->shi", A, mean)
        quad = np.einsum("shi,shi->sh", r, r) + np.einsum("shk,hk->sh", mean * mean, 1 / d)
        gauss = -0.5 * (n * math.log(2 * math.pi) + 2 * np.sum(np.log(std)))
        gauss = gauss - 0.5 * (np.sum(np.log(d), axis=-1)[None, :] + logdet + quad)
        upper = gauss + k * math.log(2.0) + g.log_prior[None, :]
        out.append(_Fitted(g, upper, mean, cov))
    # refine: the orthant term only where a hypothesis could matter; its cheap upper
    # bound (the least marginal) prunes first
    rows = np.arange(len(tw))
    best = np.full(len(tw), -np.inf)
    bounds: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = []
    for f in out:
        if f.group.k == 0:
            best = np.maximum(best, f.log_weight.max(axis=1))
            bounds.append(None)
            continue
        ub = f.log_weight + upper_bound(f.mean, f.cov)
        top = ub.argmax(axis=1)
        exact = f.log_weight[rows, top] + log_orthant(f.mean[rows, top], f.cov[rows, top])
        best = np.maximum(best, exact)
        bounds.append((ub, top, exact))
    for f, b in zip(out, bounds):
        if b is None:
            continue
        ub, top, exact = b
        todo = ub > best[:, None] - prune
        todo[rows, top] = False
        lw = np.full(ub.shape, -np.inf)  # pruned: less than e^-10 of the best each
        s_i, h_i = np.nonzero(todo)
        if len(s_i):
            lw[s_i, h_i] = f.log_weight[s_i, h_i] + log_orthant(f.mean[s_i, h_i], f.cov[s_i, h_i])
        lw[rows, top] = exact
        f.log_weight[...] = lw
    return out


def log_evidence(
    cols: SurfaceColumns, tau: np.ndarray, prior: ContactPrior, noise: TorqueNoise
) -> np.ndarray:
    """(N,) log marginal likelihood of the torques ``tau`` under ``prior`` and ``noise``."""
    _check(cols, tau, prior, noise)
    out = np.empty(len(tau))
    for sl in _chunks(len(tau), prior, noise):
        fits = _fit_mixture(cols, sl, tau[sl], prior, noise)
        out[sl] = logsumexp(np.concatenate([f.log_weight for f in fits], axis=1), axis=1)
    return out


def _check(cols: SurfaceColumns, tau, prior: ContactPrior, noise: TorqueNoise) -> np.ndarray:
    m = cols.Na.shape[2]
    if prior.phalanges != m:
        raise ParameterError(
            f"the prior is for {prior.phalanges} phalanges, the finger has {m}; fit one for "
            "this finger (handmodel.estimation.prior.fit_prior) or use "
            "ContactPrior.uninformative(m)"
        )
    return noise.vector(tau.shape[1])


def _fit_mixture(
    cols: SurfaceColumns, sl: slice, tau, prior: ContactPrior, noise, prune: float = _PRUNE
) -> list[_Fitted]:
    """:func:`_fit_chunk` for every component of the noise, weighted by its probability
    (``prune``: the margin below a component's best hypothesis under which a hypothesis
    gets weight 0, in log)."""
    out = []
    for std, log_w in noise.components(tau.shape[1]):
        for f in _fit_chunk(cols, sl, tau, prior, std, prune):
            f.log_weight[...] += log_w
            out.append(f)
    return out


def _chunks(N: int, prior: ContactPrior, noise: TorqueNoise):
    per = sum(len(g.log_prior) * max(g.k, 1) ** 2 for g in groups(prior))
    per *= sum(1 for w in noise.weights if w > 0)
    size = max(1, int(4e6 // max(per, 1)))
    return [slice(i, min(i + size, N)) for i in range(0, N, size)]


# ---------------------------------------------------------------------- posterior
def _check_options(level: float, draws: int, point: str) -> None:
    """The draws' options, checked (both solvers' rules)."""
    if not (0 < level < 1):
        raise ParameterError(f"level must be in (0, 1), got {level}")
    if int(draws) < 10:
        raise ParameterError(f"draws must be >= 10, got {draws}")
    check_point(point)


def contact_posterior(
    cols: SurfaceColumns,
    tau: np.ndarray,
    prior: ContactPrior,
    noise: TorqueNoise,
    *,
    level: float = 0.9,
    draws: int = 200,
    top: int = 48,
    seed: int = 0,
    point: str = "mean",
) -> Posterior:
    """The posterior over contact explanations of each sample (module docstring).

    Args:
        cols: The phalanges' surface columns at the samples' postures.
        tau: (N, n) torques to explain [N m].
        prior: The prior over explanations.
        noise: The torque noise.
        level: Probability of the credible intervals, in (0, 1).
        draws: Posterior draws per sample (>= 10).
        top: Draw from this many most probable hypotheses per sample.
        seed: Seed of the draws.
        point: The point estimate of the forces and tangential forces from the draws:
            ``"mean"``, ``"median"``, ``"geomedian"`` or ``"relative"``
            (:mod:`handmodel.estimation._point`); the moments are the means whatever it is.

    Raises:
        ParameterError: A prior for another number of phalanges, or bad options.
    """
    return _posterior(
        cols, tau, prior, noise, level=level, draws=draws, top=top, seed=seed, point=point
    )


def _posterior(
    cols: SurfaceColumns,
    tau: np.ndarray,
    prior: ContactPrior,
    noise: TorqueNoise,
    *,
    level: float,
    draws: int,
    top: int,
    seed: int,
    point: str,
    prune: float = _PRUNE,
    reweigh=None,
) -> Posterior:
    """:func:`contact_posterior`; ``reweigh(sl, lw)``, if given, returns the log
    weights (Nc, C H) of the (noise component, hypothesis) pairs of samples ``sl``
    from the per-sample ones ``lw`` (what the draws and subsets are then of: e.g. a
    temporal posterior's, :mod:`handmodel.estimation.temporal`)."""
    _check_options(level, draws, point)
    _check(cols, tau, prior, noise)
    N, m = len(tau), prior.phalanges
    S = int(draws)
    out = {
        "n": np.zeros((N, S, m)),
        "u": np.full((N, S, m), np.nan),
        "g": np.zeros((N, S, m)),
        "subsets": np.zeros((N, 2**m)),
        "logz": np.zeros(N),
        "mass": np.zeros(N),
    }
    for sl in _chunks(N, prior, noise):
        fits = _fit_mixture(cols, sl, tau[sl], prior, noise, prune)
        lw = np.concatenate([f.log_weight for f in fits], axis=1)  # (Nc, C H)
        if reweigh is not None:
            lw = reweigh(sl, lw)
        _chunk_posterior(fits, lw, sl, tau[sl], prior, S, top, seed, out)
    n, u, gam = out["n"], out["u"], out["g"]
    masks = np.arange(2**m)
    probability = np.stack(
        [out["subsets"][:, (masks >> j) & 1 == 1].sum(axis=1) for j in range(m)], axis=1
    )
    uu = np.nan_to_num(u)
    total = n.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        location = np.where(total > 0, (n * uu).sum(axis=1) / total, np.nan)
    q = [(1 - level) / 2, (1 + level) / 2]
    interval = np.moveaxis(np.quantile(n, q, axis=1), 0, -1)
    moments = np.stack(
        [(n * (1 - uu)).mean(axis=1), (n * uu).mean(axis=1), (gam * n).mean(axis=1)], axis=-1
    )
    forces, tangential = point_estimate(n, gam * n, point)
    return Posterior(
        forces=forces,
        tangential=tangential,
        location=location,
        probability=np.clip(probability, 0.0, 1.0),
        interval=interval,
        level=float(level),
        subsets=out["subsets"],
        log_evidence=out["logz"],
        moments=moments,
        draw_mass=out["mass"],
        point=point,
    )


#: Gibbs sweeps of the truncated Gaussian draws that rejection does not take.
_SWEEPS = 40


def _random(tau: np.ndarray, seed: int, S: int):
    """Per-sample random numbers: the hypothesis choice (Nc, S), the Gaussian draw
    (Nc, S, 3) and the Gibbs uniforms (Nc, S, sweeps, 3), from a generator seeded by
    ``seed`` and the sample's torques."""
    import zlib

    Nc = len(tau)
    uc = np.empty((Nc, S))
    z = np.empty((Nc, S, 3))
    ug = np.empty((Nc, S, _SWEEPS, 3))
    for s in range(Nc):
        rng = np.random.default_rng([seed, zlib.crc32(np.ascontiguousarray(tau[s]).tobytes())])
        uc[s] = rng.random(S)
        z[s] = rng.standard_normal((S, 3))
        ug[s] = 1.0 - rng.random((S, _SWEEPS, 3))  # (0, 1]
    return uc, z, ug


def _chunk_posterior(fits, lw, sl, tau, prior, S, top, seed, out) -> None:
    """The draws of samples ``sl`` from the log weights ``lw`` (Nc, C H) of ``fits``."""
    Nc, H = lw.shape
    logz = logsumexp(lw, axis=1)
    w = np.exp(lw - logz[:, None])
    mask_all = np.concatenate([f.group.mask for f in fits])
    sub = w @ (mask_all[:, None] == np.arange(out["subsets"].shape[1])[None, :])
    K = min(top, H)
    idx = np.argpartition(-w, K - 1, axis=1)[:, :K] if K < H else np.tile(np.arange(H), (Nc, 1))
    wk = np.take_along_axis(w, idx, axis=1)
    mass = wk.sum(axis=1)
    cum = np.cumsum(wk / mass[:, None], axis=1)
    uc, z, ug = _random(tau, seed, S)
    pick = (uc[..., None] > cum[:, None, :]).sum(axis=-1)
    pick = np.minimum(pick, K - 1)
    h = np.take_along_axis(idx, pick, axis=1)  # (Nc, S) global hypothesis index
    offsets = np.cumsum([0] + [len(f.group.log_prior) for f in fits])
    n = np.zeros((Nc, S, prior.phalanges))
    u = np.full((Nc, S, prior.phalanges), np.nan)
    gam = np.zeros((Nc, S, prior.phalanges))
    for f, lo, hi in zip(fits, offsets[:-1], offsets[1:]):
        g = f.group
        sel = (h >= lo) & (h < hi)
        if g.k == 0 or not sel.any():
            continue
        s_i, d_i = np.nonzero(sel)
        local = h[s_i, d_i] - lo
        k = g.k
        x = _truncated_normal(
            f.mean[s_i, local], f.cov[s_i, local], z[s_i, d_i, :k], ug[s_i, d_i, :, :k]
        )
        for c in range(g.k):
            j = g.members[local, c]
            n[s_i, d_i, j] = x[:, c]
            u[s_i, d_i, j] = g.u[local, c]
            gam[s_i, d_i, j] = g.gamma[local, c]
    out["n"][sl], out["u"][sl], out["g"][sl] = n, u, gam
    out["subsets"][sl], out["logz"][sl], out["mass"][sl] = sub, logz, mass


def _truncated_normal(mean: np.ndarray, cov: np.ndarray, z: np.ndarray, ug: np.ndarray):
    """One draw of ``N(mean, cov)`` restricted to ``x >= 0`` per row (M, k).

    Exact by rejection (the Gaussian draw ``mean + L z``) where it lands in the
    orthant; else a Gibbs chain of ``_SWEEPS`` sweeps from the projected draw, each
    conditional a one-dimensional truncated normal drawn by inversion of ``ug``
    (M, sweeps, k) uniforms in (0, 1].
    """
    k = mean.shape[1]
    jitter = 1e-14 * np.maximum(np.abs(np.diagonal(cov, axis1=1, axis2=2)).max(axis=1), 1e-300)
    L = np.linalg.cholesky(cov + jitter[:, None, None] * np.eye(k))
    x = mean + np.einsum("mij,mj->mi", L, z)
    bad = np.any(x < 0, axis=1)
    if not bad.any():
        return x
    mb, cb, ub = mean[bad], cov[bad], ug[bad]
    Lam = np.linalg.inv(cb + jitter[bad, None, None] * np.eye(k))
    xb = np.maximum(x[bad], 0.0)
    for sweep in range(ub.shape[1]):
        for i in range(k):
            v = 1.0 / Lam[:, i, i]
            dev = xb - mb
            dev[:, i] = 0.0
            mu = mb[:, i] - v * np.einsum("mj,mj->m", Lam[:, i, :], dev)
            xb[:, i] = _truncated_1d(mu, np.sqrt(v), ub[:, sweep, i])
    x[bad] = xb
    return x


def _truncated_1d(mu: np.ndarray, sigma: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``N(mu, sigma^2)`` restricted to ``[0, inf)`` at the uniforms ``U`` in (0, 1]."""
    a = -mu / sigma  # standardised lower bound
    tail = ndtr(-a)  # P(Z > a)
    with np.errstate(divide="ignore"):
        z = -ndtri(U * tail)
    far = ~np.isfinite(z) | (tail < 1e-300)
    if far.any():  # deep in the tail: the exponential approximation of Z | Z > a
        af = np.maximum(a[far], 1e-300)
        z[far] = af - np.log(U[far]) / af
    return np.maximum(mu + sigma * z, 0.0)
