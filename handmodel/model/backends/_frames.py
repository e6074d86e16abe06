"""Private helpers on frames shared by the backends and the finger."""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices: ``skew(v) @ w == v x w``."""
    v = np.asarray(v)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def shift(jacobians: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Translational Jacobian of the point ``origin + r`` of a frame.

    Args:
        jacobians: (..., 6, n) frame Jacobians, linear rows first, in the frame ``r``
            is expressed in [m/rad; rad/rad].
        r: (..., 3) offset of the point from the frame origin [m].

    Returns:
        (..., 3, n) ``J_lin - [r]x J_ang`` [m/rad].
    """
    return jacobians[..., :3, :] - skew(r) @ jacobians[..., 3:, :]
