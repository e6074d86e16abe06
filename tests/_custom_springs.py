"""A user's elastic field for the model-file tests (``type = "custom"``), importable as
``_custom_springs:stiffening`` from the tests folder."""

from __future__ import annotations

import numpy as np

NOT_A_FUNCTION = 3.0


def stiffening(q, k, c):
    """A stiffening spring, nonlinear in c: E = k (exp(c q) - 1) / c [N m]."""
    return k * np.expm1(c * q) / c


def stiffening_jacobian(q, k, c):
    """dE/dq (N, n, n) [N m/rad]: diagonal k exp(c q)."""
    d = np.broadcast_to(k * np.exp(c * q), np.shape(q))
    out = np.zeros((*np.shape(q), np.shape(q)[-1]))
    idx = np.arange(np.shape(q)[-1])
    out[..., idx, idx] = d
    return out
