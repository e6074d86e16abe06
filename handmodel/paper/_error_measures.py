"""Readings of the paper's error index, eq. (21), for one loaded phalanx.

Sec. V scores ``||f_hat - f_ext|| / ||f_ext||`` without saying which vectors are
stacked. The estimate of eq. (19)-(20) is normal-only: ``f_hat_k = lambda_k n_k``; the
true load is one force on phalanx ``j`` with a normal part ``N`` and a tangential part
``T`` (along the phalanx, toward the tip), zero on the others. Each reading below is a
function of the clipped estimate ``lam`` (..., m) [N], the loaded phalanx ``j`` and
``N``, ``T`` (...) [N]; it returns the dimensionless index (...).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError

#: name -> one-line description of each reading of eq. (21).
MEASURES: dict[str, str] = {
    "stacked": "2-D force of every phalanx stacked: sqrt(sum_k |f_hat_k - f_k|^2) / |f_j|",
    "loaded": "2-D force of the loaded phalanx only: |f_hat_j - f_j| / |f_j|",
    "max": "largest per-phalanx 2-D error over |f_j|: max_k |f_hat_k - f_k| / |f_j|",
    "normal": "normal components only (eq. 20's f_hat is lambda): |lam - N e_j| / N",
    "magnitude": "lambda read as force magnitudes (eq. 13): |lam - |f_j| e_j| / |f_j|",
}


def error_index(measure: str, lam, j: int, N, T) -> np.ndarray:
    """The error index of eq. (21) under one reading (see :data:`MEASURES`).

    Args:
        measure: A key of :data:`MEASURES`.
        lam: (..., m) estimated normal forces of every phalanx on the object [N].
        j: The loaded phalanx.
        N: (...) true normal force of phalanx ``j`` on the object [N], > 0.
        T: (...) true tangential force of phalanx ``j`` on the object [N].

    Raises:
        ParameterError: An unknown measure.
    """
    lam = np.asarray(lam, float)
    N = np.asarray(N, float)
    T = np.asarray(T, float)
    true = np.zeros_like(lam)
    true[..., j] = N
    normal_err = lam - true  # (..., m) error of each phalanx's normal component
    size = np.hypot(N, T)
    if measure == "stacked":
        return np.sqrt(np.sum(normal_err**2, axis=-1) + T**2) / size
    if measure == "loaded":
        return np.hypot(normal_err[..., j], T) / size
    if measure == "max":
        per = np.abs(normal_err)
        per[..., j] = np.hypot(normal_err[..., j], T)
        return per.max(axis=-1) / size
    if measure == "normal":
        return np.linalg.norm(normal_err, axis=-1) / N
    if measure == "magnitude":
        magnitude = np.zeros_like(lam)
        magnitude[..., j] = size
        return np.linalg.norm(lam - magnitude, axis=-1) / size
    raise ParameterError(f"unknown error measure {measure!r}; choose one of {sorted(MEASURES)}")
