"""Gaussian orthant probabilities ``log P(z >= 0)``, ``z ~ N(mean, cov)``, batched.

Used for the marginal likelihood of a linear-Gaussian contact model whose forces are
constrained to be non-negative (:mod:`handmodel.estimation.posterior`).

* ``k = 1``: exact, ``log Phi(mean / std)`` (``scipy.special.log_ndtr``, accurate deep
  in the tails).
* ``k >= 2`` and every marginal tail tiny (their sum below 1e-7): ``log(1 - sum)``,
  within 1e-7 of the exact value (Bonferroni's bound).
* ``k = 2``: the bivariate normal distribution function through Owen's T function
  (``scipy.special.owens_t``), exact to round-off where the probability exceeds
  ``1e-10``; below, where that formula cancels, the quadrature below.
* ``k >= 3``: by conditioning on the most restrictive variable ``z_1`` (the smallest
  ``mean / std``), ``P = Phi(a) E[P(z_rest >= 0 | z_1)]`` over ``z_1 >= 0``, the
  expectation by Gauss-Legendre quadrature in the tail probability
  ``x = P(Z > z_1 std) / Phi(a)`` (uniform on (0, 1) under the truncated law), in the
  log domain; for ``k = 3`` the inner probabilities as for ``k = 2`` (Owen's T, and
  the quadrature where it cancels: a total far in the tail stays accurate).
  ``QUADRATURE`` nodes: the relative error is below 0.5 % for probabilities above
  1e-2 (``tests/test_posterior.py`` checks against SciPy's
  ``multivariate_normal.cdf``; about 0.1 % measured down to 1e-4); such an error
  moves a model's log evidence by less than 0.005.
"""

from __future__ import annotations

import numpy as np
from scipy.special import log_ndtr, ndtr, ndtri, owens_t

#: Gauss-Legendre nodes per conditioning level.
QUADRATURE = 8

_x, _w = np.polynomial.legendre.leggauss(QUADRATURE)
_NODES = 0.5 * (_x + 1.0)  # on (0, 1)
_LOGW = np.log(0.5 * _w)  # weights summing to 1
_LOGX = np.log(_NODES)


def log_orthant(mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``log P(z >= 0)`` for ``z ~ N(mean, cov)``, batched over leading axes.

    Args:
        mean: (..., k) means.
        cov: (..., k, k) symmetric positive definite covariances.

    Returns:
        (...) log probabilities (``-inf`` never: at least about -1e300 in log terms
        of ``log_ndtr``).
    """
    k = mean.shape[-1]
    if k == 0:
        return np.zeros(mean.shape[:-1])
    if k >= 2:
        # nearly certain: 1 - sum of the marginal tails bounds P from below (Bonferroni)
        tails = ndtr(-mean / np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1))).sum(axis=-1)
        sure = tails < 1e-7
        if np.any(sure):
            out = np.empty(mean.shape[:-1])
            out[sure] = np.log1p(-tails[sure])  # within 1e-7 of log P
            rest = ~sure
            if np.any(rest):
                out[rest] = _log_orthant(mean[rest], cov[rest])
            return out
    return _log_orthant(mean, cov)


def _log_orthant(mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """:func:`log_orthant` without the shortcut for nearly certain orthants."""
    k = mean.shape[-1]
    if k == 1:
        return log_ndtr(mean[..., 0] / np.sqrt(cov[..., 0, 0]))
    if k >= 2:  # the most restrictive variable first
        a_all = mean / np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1))
        order = np.argsort(a_all, axis=-1)
        mean = np.take_along_axis(mean, order, axis=-1)
        cov = np.take_along_axis(
            np.take_along_axis(cov, order[..., :, None], -2), order[..., None, :], -1
        )
    if k == 2:
        exact = _bivariate(mean, cov)
        out = np.log(np.maximum(exact, 1e-300))
        small = exact <= 1e-10  # where the closed form cancels: the quadrature
        if np.any(small):
            out[small] = _conditioned(mean[small], cov[small])
        return out
    return _conditioned(mean, cov)


def _conditioned(mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``log P(z >= 0)`` by quadrature over the first variable (module docstring)."""
    k = mean.shape[-1]
    s1 = np.sqrt(cov[..., 0, 0])
    a = mean[..., 0] / s1
    head = log_ndtr(a)
    if k == 1:
        return head
    # z_1 = mean_1 + s1 * y with y = -ndtri(x Phi(a)): P(Y > y) = x Phi(a), x in (0, 1)
    y = -ndtri(np.exp(np.minimum(head[..., None] + _LOGX, 0.0)))  # (..., Q)
    y = np.where(np.isfinite(y), y, -a[..., None])
    c1 = cov[..., 1:, 0] / s1[..., None]  # (..., k-1) cov(z_rest, y std)
    cond_mean = mean[..., 1:, None] + c1[..., :, None] * y[..., None, :]  # (..., k-1, Q)
    cond_cov = cov[..., 1:, 1:] - c1[..., :, None] * c1[..., None, :]
    cm = np.moveaxis(cond_mean, -1, -2)  # (..., Q, k-1)
    cc = np.broadcast_to(cond_cov[..., None, :, :], (*cm.shape, k - 1))
    if k == 3:  # the closed form inside, and its quadrature where it cancels
        inner = _log_orthant(cm, cc) + _LOGW
    else:
        inner = log_orthant(cm, cc) + _LOGW  # (..., Q)
    top = inner.max(axis=-1)
    safe = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):  # -inf: impossible
        return head + safe + np.log(np.sum(np.exp(inner - safe[..., None]), axis=-1))


def upper_bound(mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """A cheap upper bound of :func:`log_orthant`: the least marginal ``log Phi``."""
    if mean.shape[-1] == 0:
        return np.zeros(mean.shape[:-1])
    sd = np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1))
    return log_ndtr(mean / sd).min(axis=-1)


def _bivariate(mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``P(z >= 0)`` for 2-D Gaussians: ``Phi2(a1, a2; rho)`` through Owen's T."""
    s = np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1))
    h, k = mean[..., 0] / s[..., 0], mean[..., 1] / s[..., 1]
    rho = np.clip(cov[..., 0, 1] / (s[..., 0] * s[..., 1]), -1 + 1e-12, 1 - 1e-12)
    h = np.where(h == 0, 1e-15, h)
    k = np.where(k == 0, 1e-15, k)
    r = np.sqrt(1 - rho * rho)
    beta = np.where(h * k > 0, 0.0, 0.5)
    p = 0.5 * ndtr(h) + 0.5 * ndtr(k)
    p = p - owens_t(h, (k - rho * h) / (h * r)) - owens_t(k, (h - rho * k) / (k * r)) - beta
    return np.clip(p, 0.0, 1.0)
