"""Tendon transmission and motor model.

The tendon force ``f`` [N] enters the balance through the moment arms ``r`` [m]: the
generalised force on each independent coordinate per newton of tendon tension (the
column ``R^T`` of the paper for one actuator). For a rolling joint whose two halves each
see the tendon at radius ``rho``, the moment arm on the half-angle coordinate is
``2 rho``. The motor relation is the paper's static ``f = alpha_M i``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._validation import as_samples
from ..exceptions import ParameterError, UnknownNameError


@dataclass(frozen=True)
class Transmission:
    """Moment arms of one tendon on the independent coordinates.

    Attributes:
        r: (n,) generalised force per newton of tendon force [m] (N m/N).
    """

    r: np.ndarray

    def __post_init__(self) -> None:
        r = np.array(self.r, dtype=float).reshape(-1)
        if r.size == 0 or not np.all(np.isfinite(r)):
            raise ParameterError(f"moment arms r must be finite numbers [m], got {self.r!r}")
        r.setflags(write=False)
        object.__setattr__(self, "r", r)

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return len(self.r)

    def torque(self, f) -> np.ndarray:
        """``r f`` [N m]: (n,) for scalar f, (N, n) for (N,) f [N]."""
        f_arr = np.asarray(f, dtype=float)
        if f_arr.ndim == 0:
            return self.r * float(f_arr)
        f_arr = as_samples(f_arr, len(f_arr), "f")
        return f_arr[:, None] * self.r


@dataclass(frozen=True)
class Motor:
    """Static motor model ``f = alpha_M i``.

    Attributes:
        alpha: Tendon force per ampere [N/A]: the motor's torque constant times its
            gear ratio, divided by the pulley radius.
        offset: Current at zero force (friction, bias) [A].
    """

    alpha: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.alpha) or self.alpha <= 0:
            raise ParameterError(f"alpha must be a positive number [N/A], got {self.alpha}")
        if not np.isfinite(self.offset):
            raise ParameterError(f"offset must be finite [A], got {self.offset}")

    def force(self, current) -> np.ndarray:
        """Tendon force [N] from motor current [A]."""
        return self.alpha * (np.asarray(current, dtype=float) - self.offset)

    def current(self, force) -> np.ndarray:
        """Motor current [A] that produces a tendon force [N]."""
        return np.asarray(force, dtype=float) / self.alpha + self.offset


# ---------------------------------------------------------------------- transmission
@dataclass(frozen=True)
class HandTransmission:
    """One tendon, one motor, every finger: moment arms per finger [m].

    Attributes:
        arms: ``{finger: Transmission}``, each (n_finger,) generalised force per newton of
            tendon force on that finger's independent coordinates [m].
    """

    arms: Mapping[str, Transmission]

    def __post_init__(self) -> None:
        arms = {}
        for name, t in dict(self.arms).items():
            arms[name] = t if isinstance(t, Transmission) else Transmission(t)
        object.__setattr__(self, "arms", arms)

    def __getitem__(self, finger: str) -> Transmission:
        try:
            return self.arms[finger]
        except KeyError:
            raise UnknownNameError("finger", finger, self.arms) from None

    @property
    def r(self) -> np.ndarray:
        """All moment arms, fingers in order, concatenated [m]."""
        return np.concatenate([t.r for t in self.arms.values()])

    def torque(self, f) -> dict[str, np.ndarray]:
        """``{finger: r f}`` [N m] for tendon force ``f`` [N] (scalar or (N,))."""
        return {name: t.torque(f) for name, t in self.arms.items()}
