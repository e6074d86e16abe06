"""Moments of a rectified Gaussian, ``Y = max(X, 0)`` with ``X ~ N(mu, sigma^2)``.

With ``a = mu / sigma``, ``Phi`` and ``phi`` the standard normal CDF and density and
``Q = 1 - Phi``::

    E[Y]   = sigma (a Phi(a) + phi(a))
    Var[Y] = sigma^2 (Phi + a^2 Phi Q - a phi (Phi - Q) - phi^2)

The variance is the textbook ``E[Y^2] - E[Y]^2`` with ``E[Y^2] = sigma^2 ((a^2 + 1) Phi
+ a phi)``, regrouped so that no two large terms cancel when ``a`` is large (``Phi``
and ``Q`` are both computed, not one from the other). ``sigma = 0`` is the
deterministic limit: ``E[Y] = max(mu, 0)``, ``Var[Y] = 0``.
"""

from __future__ import annotations

import numpy as np


def rectified_moments(mu, sigma) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of ``max(X, 0)``, ``X ~ N(mu, sigma^2)``, elementwise.

    Args:
        mu: Means of the unclipped variables (any unit, here [N]).
        sigma: Their standard deviations (same unit), >= 0.

    Returns:
        ``(mean, std)`` of the clipped variables, broadcast to a common shape.
    """
    from scipy.special import ndtr

    mu, sigma = np.broadcast_arrays(np.asarray(mu, float), np.asarray(sigma, float))
    pos = sigma > 0
    s = np.where(pos, sigma, 1.0)
    a = np.where(pos, mu / s, 0.0)
    Phi, Q = ndtr(a), ndtr(-a)
    phi = np.exp(-0.5 * a * a) / np.sqrt(2.0 * np.pi)
    mean = s * (a * Phi + phi)
    var = s * s * (Phi + a * a * Phi * Q - a * phi * (Phi - Q) - phi * phi)
    mean = np.where(pos, mean, np.maximum(mu, 0.0))
    std = np.where(pos, np.sqrt(np.maximum(var, 0.0)), 0.0)
    return mean, std
