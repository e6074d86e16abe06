"""Uncertainty of the force estimate: by linearisation, through the clipping, or sampled.

The estimate ``lambda(x)`` is a function of its inputs ``x``: the joint coordinates
``q`` [rad] (IMU or encoder noise), the tendon force ``f`` [N] (current and motor
constant noise) and the model parameters (e.g. the ligament stiffness ``k`` [N/m] and
pre-stretch ``P`` [-], the moment arms ``r`` [m]). With independent input errors of
standard deviations ``sigma_i``, the first-order covariance of the estimate is::

    Cov(lambda) = sum_i (d lambda / d x_i) (d lambda / d x_i)^T sigma_i^2     [N^2]

The derivatives are central finite differences of the whole estimator (build and solve),
so the same code serves every method. For a method that makes a discrete choice
per sample (``"located"`` and its contact model, see
:attr:`~handmodel.estimation.methods.Method.conditional`) the choice each sample made
is held fixed while differencing (the covariance is conditional on the detected
contacts: an exact-fit model test would otherwise switch models under an infinitesimal
perturbation).

**Through the clipping.** For a method whose forces are the unclipped solution clipped
at zero, ``forces = [raw]^+`` (the paper's eq. 19, :attr:`Method.clips
<handmodel.estimation.methods.Method.clips>`), the linearisation of ``forces`` gives a
clipped phalanx zero variance, though noise of the inputs moves ``raw`` across zero.
Here ``raw`` is smooth in the inputs and is linearised instead: ``raw ~ N(raw(x),
Cov(raw))``, so each clipped force ``[raw_j]^+`` is a rectified Gaussian, with the mean
and standard deviation of :func:`~handmodel.estimation._rectified.rectified_moments`
(closed form). Its ``bias`` is that mean minus the reported force: positive near and
below zero (the clip keeps the positive draws), zero far above. Samples with a
coordinate at a joint stop (re-solved with the stop reactions) and the other methods,
whose non-negativity is a constraint of the solve, have no such closed form: their
``std`` is the linearisation's, and forces held at zero by the constraint are flagged
(``ForceUncertainty.unresolved``); ``Noise(samples=...)`` samples any method instead.

**Sampled.** ``Noise(samples=S)`` draws ``S`` sets of inputs from the independent
Gaussians, reruns the whole estimator on each (no linearisation, no held choice) and
reports the sample mean, standard deviation and bias of the forces.

Use it through ``ContactEstimator.estimate(q, f, g, noise=Noise(...))``, which fills
``Estimate.covariance`` (the linearisation of ``forces``), ``Estimate.uncertainty`` (a
:class:`ForceUncertainty`) and ``Estimate.std`` (the uncertainty's standard deviation).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_batch, as_tendon_force, unbatch
from ..exceptions import ParameterError
from ..terms.transmission import Transmission
from ._rectified import rectified_moments
from .methods import METHODS

__all__ = ["ForceUncertainty", "Noise", "estimate_with_covariance", "force_sensitivities"]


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
        samples: ``0`` (default): linearise, through the clipping in closed form where
            the method clips; ``S >= 2``: sample ``S`` input draws instead and rerun
            the whole estimator on each.
        seed: Seed of the draws (``samples``); ``None``: fresh entropy.
    """

    # The default is an array-like like any argument: __post_init__ stores an array.
    q: np.ndarray = 0.0  # type: ignore[assignment]
    f: float = 0.0
    parameters: Mapping[str, np.ndarray] = field(default_factory=dict)
    step: float = 1e-6
    samples: int = 0
    seed: int | None = None

    if TYPE_CHECKING:  # the constructor takes array-likes; __post_init__ stores arrays

        def __init__(
            self,
            q: ArrayLike = 0.0,
            f: float = 0.0,
            parameters: Mapping[str, ArrayLike] = ...,  # default: none
            step: float = 1e-6,
        ) -> None: ...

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
        if (
            isinstance(self.samples, bool)
            or not isinstance(self.samples, (int, np.integer))
            or self.samples < 0
            or self.samples == 1
        ):
            raise ParameterError(
                f"Noise.samples must be 0 (linearise) or a number of draws >= 2, got "
                f"{self.samples!r}"
            )
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
        ):
            raise ParameterError(f"Noise.seed must be an integer or None, got {self.seed!r}")
        object.__setattr__(self, "samples", int(self.samples))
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


def force_sensitivities(
    estimator, q, f, g, noise: Noise, *, of: str = "forces"
) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives of the estimated forces w.r.t. every noisy input.

    Args:
        of: ``"forces"`` or ``"raw"`` (the solution before clipping).

    Returns:
        D: (N, m, p) ``d forces / d x_i`` (or ``d raw / d x_i``) for the p inputs with
            nonzero noise.
        sigma: (p,) their standard deviations.
    """
    if of not in ("forces", "raw"):
        raise ParameterError(f"of must be 'forces' or 'raw', got {of!r}")
    fg = estimator.finger
    qa, _ = as_batch(q, fg.n, "q")
    N = len(qa)
    fa = as_tendon_force(f, N)
    if noise.q.size not in (1, fg.n):
        raise ParameterError(
            f"Noise.q has {noise.q.size} values but the finger has {fg.n} coordinates"
        )
    forces = _forces_function(estimator, qa, fa, g, of)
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


def _forces_function(estimator, qa: np.ndarray, fa: np.ndarray, g, of: str = "forces"):
    """``forces(est, q, f)`` (N, m) [N] for differencing (``of="raw"``: the solution
    before clipping), with the method's discrete choices at ``(qa, fa)`` held fixed if
    it makes any."""
    N, m = len(qa), estimator.finger.m
    conditional = METHODS[estimator.method].conditional
    if conditional is None:

        def forces(est, qq, ff):
            return np.asarray(getattr(est.solve(est.build(qq, ff, g)), of)).reshape(N, m)

        return forces
    held = estimator.solve(estimator.build(qa, fa, g)).details

    def held_forces(est, qq, ff):
        return conditional(est.build(qq, ff, g), est, held)

    return held_forces


@dataclass(frozen=True)
class ForceUncertainty:
    """The spread of the estimated forces under the input noise.

    Arrays are (N, m), one per sample and phalanx (the sample axis dropped for one
    sample), in [N].

    Attributes:
        model: How each value was obtained: ``"rectified"`` (the method clips, see
            :attr:`Method.clips <handmodel.estimation.methods.Method.clips>`: the
            linearised Gaussian of ``raw`` through the clip at zero, in closed form, on
            the samples with no coordinate at a joint stop; the linearisation on the
            others), ``"linear"`` (the linearisation of ``forces``) or ``"sampled"``
            (``Noise.samples`` draws).
        mean: Expected estimated force [N].
        std: Standard deviation of the estimated force [N].
        bias: ``mean - forces`` [N]: how far the average estimate under this noise
            lies from the one reported (for a clipped force, positive).
        raw_std: Standard deviation of the unclipped solution ``raw`` by linearisation
            [N] (``"rectified"``; else the linearisation of ``forces``; ``"sampled"``:
            the sample std of ``raw``).
        rectified: Which values went through the closed form.
        unresolved: Forces at zero whose zero ``std`` is the linearisation's, not a
            statement about the noise: held at zero by a constraint of the solve (or a
            joint stop, or outside the detected contact model), where a perturbation
            can make them positive. Sample (``Noise(samples=...)``) to resolve them.
        samples: Number of draws (``"sampled"``), else 0.
    """

    model: str
    mean: np.ndarray
    std: np.ndarray
    bias: np.ndarray
    raw_std: np.ndarray
    rectified: np.ndarray
    unresolved: np.ndarray
    samples: int = 0

    def __post_init__(self) -> None:
        if self.model not in ("rectified", "linear", "sampled"):
            raise ParameterError(
                f"ForceUncertainty.model must be 'rectified', 'linear' or 'sampled', got "
                f"{self.model!r}"
            )


def estimate_with_covariance(estimator, q, f, g, noise: Noise):
    """The estimate at ``(q, f, g)`` with ``covariance`` and ``uncertainty`` filled.

    Args:
        estimator: A :class:`~handmodel.ContactEstimator`.
        q: As for :meth:`ContactEstimator.build`.
        f: As for :meth:`ContactEstimator.build`.
        g: As for :meth:`ContactEstimator.build`.
        noise: The input standard deviations.

    Returns:
        The :class:`~handmodel.Estimate` with ``covariance`` (N, m, m) [N^2] (or
        (m, m) for one sample), the first-order covariance of ``forces``, and
        ``uncertainty`` (:class:`ForceUncertainty`): through the clipping for a
        method that clips, sampled with ``noise.samples``.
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
    forces = np.atleast_2d(result.forces)
    raw = np.atleast_2d(result.raw)
    at = np.atleast_2d(result.at_limit)
    clips = METHODS[estimator.method].clips
    D, sigma = force_sensitivities(estimator, q, f, g, noise, of="raw" if clips else "forces")
    # the closed form holds where forces = [raw]^+ with raw smooth: off the joint stops
    rect = np.broadcast_to((np.all(at == 0, axis=1) & clips)[:, None], forces.shape)
    D_forces = np.where(rect[..., None], D * (raw > 0)[..., None], D)
    cov = np.einsum("nip,p,njp->nij", D_forces, sigma**2, D_forces)
    lin_std = np.sqrt(np.maximum(np.diagonal(cov, axis1=-2, axis2=-1), 0.0))
    raw_std = np.sqrt(np.einsum("nip,p->ni", D * D, sigma**2))
    if noise.samples:
        unc = _sampled(estimator, q, f, g, noise, forces)
    else:
        mean_r, std_r = rectified_moments(raw, raw_std)
        unc = ForceUncertainty(
            model="rectified" if clips else "linear",
            mean=np.where(rect, mean_r, forces),
            std=np.where(rect, std_r, lin_std),
            bias=np.where(rect, mean_r - forces, 0.0),
            raw_std=np.where(rect, raw_std, lin_std),
            rectified=rect.copy(),
            unresolved=~rect & (forces <= 0.0) & (lin_std == 0.0) & bool(sigma.size),
        )
    if np.ndim(result.forces) == 1:
        cov, unc = cov[0], unbatch(unc)
    return dataclasses.replace(result, covariance=cov, uncertainty=unc)


def _sampled(estimator, q, f, g, noise: Noise, forces: np.ndarray) -> ForceUncertainty:
    """Monte Carlo: ``noise.samples`` draws of every noisy input, the whole estimator
    rerun on each; sample mean, std (``ddof=1``) and bias of the forces."""
    fg = estimator.finger
    qa, _ = as_batch(q, fg.n, "q")
    N = len(qa)
    fa = as_tendon_force(f, N)
    S = noise.samples
    rng = np.random.default_rng(noise.seed)
    sq = np.broadcast_to(noise.q, (fg.n,))
    values = {name: _parameter_value(estimator, name) for name in noise.parameters}
    if not values:  # inputs only: one batch of S N samples
        qq = qa[None] + rng.normal(size=(S, *qa.shape)) * sq
        ff = fa[None] + rng.normal(size=(S, N)) * noise.f
        gg = g if g is None or np.ndim(g) == 1 else np.tile(np.asarray(g, float), (S, 1))
        res = estimator.solve(estimator.build(qq.reshape(S * N, fg.n), ff.ravel(), gg))
        draws_f = np.asarray(res.forces).reshape(S, N, fg.m)
        draws_r = np.asarray(res.raw).reshape(S, N, fg.m)
    else:  # a model per draw
        draws_f, draws_r = np.empty((S, N, fg.m)), np.empty((S, N, fg.m))
        for s in range(S):
            est = estimator
            for name, std in noise.parameters.items():
                v = values[name]
                est = _with_parameter(est, name, v + rng.normal(size=v.shape) * std)
            qq = qa + rng.normal(size=qa.shape) * sq
            ff = fa + rng.normal(size=N) * noise.f
            res = est.solve(est.build(qq, ff, g))
            draws_f[s] = np.asarray(res.forces).reshape(N, fg.m)
            draws_r[s] = np.asarray(res.raw).reshape(N, fg.m)
    mean = draws_f.mean(axis=0)
    none = np.zeros(forces.shape, bool)
    return ForceUncertainty(
        model="sampled",
        mean=mean,
        std=draws_f.std(axis=0, ddof=1),
        bias=mean - forces,
        raw_std=draws_r.std(axis=0, ddof=1),
        rectified=none,
        unresolved=none.copy(),
        samples=S,
    )
