"""Uncertainty of the force estimate by linearisation.

The estimate ``lambda(x)`` is a function of its inputs ``x``: the joint coordinates
``q`` [rad] (IMU or encoder noise), the tendon force ``f`` [N] (current and motor
constant noise) and the model parameters (e.g. the ligament stiffness ``k`` [N/m] and
pre-stretch ``P`` [-], the moment arms ``r`` [m]). With independent input errors of
standard deviations ``sigma_i``, the first-order covariance of the estimate is::

    Cov(lambda) = sum_i (d lambda / d x_i) (d lambda / d x_i)^T sigma_i^2     [N^2]

The derivatives are central finite differences of the whole estimator (build and solve),
so the same code serves every method; where the estimate is not smooth (a force
clipped to zero) the difference quotient is the average slope across the step, and a
force that stays clipped has zero variance. For a method that makes a discrete choice
per sample (``"located"`` and its contact model, see
:attr:`~handmodel.estimation.methods.Method.conditional`) the choice each sample made
is held fixed while differencing (the covariance is conditional on the detected
contacts: an exact-fit model test would otherwise switch models under an infinitesimal
perturbation). Use it through
``ContactEstimator.estimate(q, f, g, noise=Noise(...))``, which fills
``Estimate.covariance`` (and ``Estimate.std``).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_batch, as_samples
from ..exceptions import ParameterError
from ..terms.transmission import Transmission
from .methods import METHODS

__all__ = ["Noise", "estimate_with_covariance", "force_sensitivities"]


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the estimator's inputs, assumed independent.

    Attributes:
        q: Joint-coordinate noise [rad], a scalar or one per coordinate (the
            independent coordinates: half angles for rolling joints).
        f: Tendon-force noise [N].
        parameters: ``{name: std}`` for model parameters: a field of the elastic
            model (e.g. ``"k"`` [N/m], ``"P"`` [-] of :class:`~handmodel.SoftHandLigament`)
            or ``"r"``, the tendon moment arms [m]; a scalar or one per coordinate.
        step: Relative finite-difference step: each input moves by ``step`` times
            its magnitude (at least ``step`` times its standard deviation).
    """

    q: float | np.ndarray = 0.0
    f: float = 0.0
    parameters: Mapping[str, float | np.ndarray] = field(default_factory=dict)
    step: float = 1e-6

    def __post_init__(self) -> None:
        q = _deviations(self.q, "Noise.q", " [rad]")
        if not (np.isfinite(self.f) and self.f >= 0):
            raise ParameterError(f"Noise.f must be a standard deviation >= 0 [N], got {self.f}")
        params = {
            name: _deviations(v, f"Noise.parameters[{name!r}]")
            for name, v in dict(self.parameters).items()
        }
        if not (np.isfinite(self.step) and 0 < self.step < 1e-2):
            raise ParameterError(f"Noise.step must be in (0, 0.01), got {self.step}")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "f", float(self.f))
        object.__setattr__(self, "parameters", params)


def _deviations(value, label: str, unit: str = "") -> np.ndarray:
    """Standard deviations (k,) >= 0 from a scalar or a sequence."""
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ParameterError(f"{label} must be standard deviations >= 0{unit}, got {value}")
    return a


def _with_parameter(estimator, name: str, value: np.ndarray):
    """A shallow copy of the estimator with one model parameter replaced."""
    est = copy.copy(estimator)
    if name == "r":
        est.transmission = Transmission(value)
        return est
    elastic = estimator.elastic
    names = (
        [f.name for f in dataclasses.fields(elastic) if f.init]
        if dataclasses.is_dataclass(elastic)
        else []
    )
    if name not in names:
        raise ParameterError(
            f"unknown parameter {name!r} in Noise.parameters; valid: 'r' (moment arms) "
            + (f"or a field of {type(elastic).__name__}: {', '.join(names)}" if names else "")
        )
    est.elastic = dataclasses.replace(elastic, **{name: value})
    return est


def _parameter_value(estimator, name: str) -> np.ndarray:
    if name == "r":
        return np.array(estimator.transmission.r, dtype=float)
    value = getattr(estimator.elastic, name, None)
    if value is None:
        _with_parameter(estimator, name, np.zeros(1))  # raises with the valid names
    return np.atleast_1d(np.asarray(value, dtype=float)).copy()


def force_sensitivities(estimator, q, f, g, noise: Noise) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of the estimated forces w.r.t. every noisy input.

    Returns:
        D: (N, m, p) ``d forces / d x_i`` for the p inputs with nonzero noise.
        sigma: (p,) their standard deviations.
    """
    fg = estimator.finger
    qa, _ = as_batch(q, fg.n, "q")
    N = len(qa)
    fa = as_samples(f, N, "f")
    if noise.q.size not in (1, fg.n):
        raise ParameterError(
            f"Noise.q has {noise.q.size} values but the finger has {fg.n} coordinates"
        )
    forces = _forces_function(estimator, qa, fa, g)
    cols = [
        *_input_columns(estimator, forces, qa, fa, noise),
        *_parameter_columns(estimator, forces, qa, fa, noise),
    ]
    if not cols:
        return np.zeros((N, fg.m, 0)), np.zeros(0)
    return np.stack([c for c, _ in cols], axis=-1), np.array([sd for _, sd in cols])


def _input_columns(estimator, forces, qa, fa, noise: Noise) -> list[tuple[np.ndarray, float]]:
    """``(d forces / d x, sigma)`` for the noisy coordinates and the tendon force."""
    n, h = estimator.finger.n, noise.step
    sq = np.broadcast_to(noise.q, (n,))
    out = []
    for i in np.flatnonzero(sq):
        d = np.zeros(n)
        d[i] = h * max(np.abs(qa[:, i]).max(), sq[i], 1e-3)
        up, dn = forces(estimator, qa + d, fa), forces(estimator, qa - d, fa)
        out.append(((up - dn) / (2 * d[i]), sq[i]))
    if noise.f > 0:
        df = h * max(np.abs(fa).max(), noise.f, 1e-3)
        up, dn = forces(estimator, qa, fa + df), forces(estimator, qa, fa - df)
        out.append(((up - dn) / (2 * df), noise.f))
    return out


def _parameter_columns(estimator, forces, qa, fa, noise: Noise) -> list[tuple[np.ndarray, float]]:
    """``(d forces / d p, sigma)`` for every noisy model parameter."""
    out = []
    for name, std in noise.parameters.items():
        value = _parameter_value(estimator, name)
        if std.size not in (1, value.size):
            raise ParameterError(
                f"Noise.parameters[{name!r}] has {std.size} values for {value.size} parameters"
            )
        std = np.broadcast_to(std, value.shape)
        for i in np.flatnonzero(std):
            dv = noise.step * max(abs(value[i]), std[i], 1e-12)
            vu, vd = value.copy(), value.copy()
            vu[i] += dv
            vd[i] -= dv
            up = forces(_with_parameter(estimator, name, vu), qa, fa)
            dn = forces(_with_parameter(estimator, name, vd), qa, fa)
            out.append(((up - dn) / (2 * dv), std[i]))
    return out


def _forces_function(estimator, qa: np.ndarray, fa: np.ndarray, g):
    """``forces(est, q, f)`` (N, m) [N] for differencing, with the method's discrete
    choices at ``(qa, fa)`` held fixed if it makes any."""
    N, m = len(qa), estimator.finger.m
    conditional = METHODS[estimator.method].conditional
    if conditional is None:

        def forces(est, qq, ff):
            return np.asarray(est.solve(est.build(qq, ff, g)).forces).reshape(N, m)

        return forces
    held = estimator.solve(estimator.build(qa, fa, g)).details

    def held_forces(est, qq, ff):
        return conditional(est.build(qq, ff, g), est, held)

    return held_forces


def estimate_with_covariance(estimator, q, f, g, noise: Noise):
    """The estimate at ``(q, f, g)`` with ``covariance`` filled by linearisation.

    Args:
        estimator: A :class:`~handmodel.ContactEstimator`.
        q: As for :meth:`ContactEstimator.build`.
        f: As for :meth:`ContactEstimator.build`.
        g: As for :meth:`ContactEstimator.build`.
        noise: The input standard deviations.

    Returns:
        The :class:`~handmodel.Estimate` with ``covariance`` (N, m, m) [N^2] (or
        (m, m) for one sample).
    """
    if not isinstance(noise, Noise):
        raise ParameterError(f"noise must be a handmodel.Noise, got {noise!r}")
    if not METHODS[estimator.method].linearisable:
        raise ParameterError(
            f"method {estimator.method!r} is not linearised (its estimate is a Monte Carlo "
            "average): its own credible intervals are in Estimate.details.interval; give "
            "the sensing noise as its torque_noise option instead of noise="
        )
    result = estimator.solve(estimator.build(q, f, g))
    D, sigma = force_sensitivities(estimator, q, f, g, noise)
    cov = np.einsum("nip,p,njp->nij", D, sigma**2, D)
    if np.ndim(result.forces) == 1:
        cov = cov[0]
    return dataclasses.replace(result, covariance=cov)
