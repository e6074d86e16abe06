"""Closed-form inverses and log-determinants of batched 1x1, 2x2 and 3x3 symmetric
positive definite matrices (the posterior's per-hypothesis precisions): the adjugate
of the matrix scaled to a unit diagonal (``S M S``, ``S = diag(M)^-1/2``), which keeps
the cofactors' cancellation to the matrix's correlation, not its scale."""

from __future__ import annotations

import numpy as np

__all__ = ["spd_inverse"]


def spd_inverse(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(M^-1, log det M)`` of (..., k, k) symmetric positive definite matrices.

    ``k <= 3`` in closed form; larger ``k`` through the Cholesky factor.
    """
    k = M.shape[-1]
    if k > 3:
        L = np.linalg.cholesky(M)
        Linv = np.linalg.inv(L)
        logdet = 2 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
        return np.einsum("...ji,...jk->...ik", Linv, Linv), logdet
    d = np.diagonal(M, axis1=-2, axis2=-1)
    s = 1.0 / np.sqrt(d)
    C = M * s[..., :, None] * s[..., None, :]  # unit diagonal
    log_scale = np.sum(np.log(d), axis=-1)
    if k == 1:
        return 1.0 / M, np.log(M[..., 0, 0])
    if k == 2:
        r = C[..., 0, 1]
        det = 1.0 - r * r
        inv = np.empty_like(C)
        inv[..., 0, 0] = inv[..., 1, 1] = 1.0 / det
        inv[..., 0, 1] = inv[..., 1, 0] = -r / det
    else:
        a, b, c = C[..., 0, 1], C[..., 0, 2], C[..., 1, 2]
        c00, c11, c22 = 1.0 - c * c, 1.0 - b * b, 1.0 - a * a
        c01, c02, c12 = b * c - a, a * c - b, a * b - c
        det = c00 + a * c01 + b * c02
        inv = np.empty_like(C)
        inv[..., 0, 0], inv[..., 1, 1], inv[..., 2, 2] = c00 / det, c11 / det, c22 / det
        inv[..., 0, 1] = inv[..., 1, 0] = c01 / det
        inv[..., 0, 2] = inv[..., 2, 0] = c02 / det
        inv[..., 1, 2] = inv[..., 2, 1] = c12 / det
    inv = inv * s[..., :, None] * s[..., None, :]
    return inv, np.log(det) + log_scale
