"""Batched small linear algebra of the quasi-static solver: rotations, cross products,
generalised forces and square solves over a leading case axis."""

from __future__ import annotations

import numpy as np


def rotate(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, m, 3, 3) rotations applied to (N, m, 3) vectors."""
    return (rot @ v[..., None])[..., 0]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of broadcast (..., 3) vectors."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def generalise(F: np.ndarray, mom: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """``sum_k J_lin,k^T F_k + J_ang,k^T mom_k`` for (N, m, 6, n) link Jacobians."""
    N, m, _, n = jac.shape
    w = np.concatenate([F, mom], axis=-1).reshape(N, 1, 6 * m)
    return (w @ jac.reshape(N, 6 * m, n))[:, 0, :]


def solve_batched(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve each ``A[s] x = b[s]``; singular systems get the least-squares step."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.einsum("nij,nj->ni", np.linalg.pinv(A), b)
