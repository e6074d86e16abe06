"""The torque noise of the ``"auto"`` estimator (:mod:`handmodel.estimation.posterior`):
what no contact explanation accounts for, Gaussian or a scale mixture of Gaussians."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError

__all__ = ["TorqueNoise"]


@dataclass(frozen=True)
class TorqueNoise:
    """Noise on the torques the contacts explain: independent per coordinate, Gaussian
    or a scale mixture of Gaussians (``e ~ sum_c w_c N(0, (s_c std)^2)``: heavier tails,
    for the modelling error the candidates leave).

    Attributes:
        std: Standard deviation [N m], one value or one per coordinate (> 0).
        scales: Factors ``s_c`` of the mixture's components (> 0); ``(1.0,)``: Gaussian.
        weights: Their probabilities ``w_c`` (>= 0, summing to 1).
    """

    std: float | tuple[float, ...]
    scales: tuple[float, ...] = (1.0,)
    weights: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        s = np.atleast_1d(np.asarray(self.std, dtype=float))
        if s.ndim != 1 or not np.all(np.isfinite(s)) or not np.all(s > 0):
            raise ParameterError(f"TorqueNoise.std must be > 0 [N m], got {self.std}")
        object.__setattr__(self, "std", float(s[0]) if len(s) == 1 else tuple(s.tolist()))
        sc = np.atleast_1d(np.asarray(self.scales, dtype=float))
        w = np.atleast_1d(np.asarray(self.weights, dtype=float))
        if sc.ndim != 1 or not np.all(np.isfinite(sc)) or not np.all(sc > 0):
            raise ParameterError(f"TorqueNoise.scales must be > 0, got {self.scales}")
        if w.shape != sc.shape or not np.all(w >= 0) or abs(w.sum() - 1) > 1e-6:
            raise ParameterError(
                f"TorqueNoise.weights must be {len(sc)} probabilities summing to 1 (one per "
                f"scale), got {self.weights}"
            )
        object.__setattr__(self, "scales", tuple(sc.tolist()))
        object.__setattr__(self, "weights", tuple(w.tolist()))

    def components(self, n: int) -> list[tuple[np.ndarray, float]]:
        """The mixture's components with weight > 0: ``(std_vector [N m], log w)``."""
        v = self.vector(n)
        return [(v * s, math.log(w)) for s, w in zip(self.scales, self.weights) if w > 0]

    def vector(self, n: int) -> np.ndarray:
        """(n,) standard deviations [N m]."""
        s = np.atleast_1d(np.asarray(self.std, dtype=float))
        if len(s) not in (1, n):
            raise ParameterError(
                f"TorqueNoise.std has {len(s)} values; the finger has {n} coordinates"
            )
        return np.broadcast_to(s, (n,)).copy()
