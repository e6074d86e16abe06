"""The compiled ``"auto"`` posterior (optional: numba), and which path runs.

:func:`compiled_posterior` computes what
:func:`handmodel.estimation.posterior.contact_posterior` (the NumPy path, the
reference) computes, one sample at a time in compiled loops
(:mod:`handmodel.estimation._posterior_kernel`: the weights;
:mod:`handmodel.estimation._posterior_draws`: the draws and their reductions). The
contact probabilities, subset probabilities and log evidence agree with the
reference to round-off; the posterior means and intervals are Monte Carlo from other
random numbers (same law; see :mod:`handmodel.estimation._posterior_draws`).

The kernels know nothing of the prior's structure: :func:`hypothesis_arrays` turns a
:class:`~handmodel.estimation.prior.ContactPrior` into the hypotheses' columns (as
weights of the basis columns ``Na, Nb, T`` of each phalanx), prior variances, log
prior probabilities and subset masks, and :class:`TorqueNoise` into its components.

``method="auto"`` takes this path when numba is installed (its ``solver`` option:
``"auto"``, ``"compiled"`` or ``"reference"``, as the relaxed methods'); ``pip install
'handmodel[fast]'``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import OptionalDependencyError, ParameterError
from ._hypotheses import _Key
from ._hypotheses import groups as hypothesis_groups
from .posterior import Posterior, _check, _check_options
from .prior import ContactPrior
from .relaxed import SurfaceColumns
from .torque_noise import TorqueNoise

__all__ = ["Hypotheses", "compiled_posterior", "compiled_reason", "hypothesis_arrays"]


def _kernel():
    from . import _posterior_draws

    return _posterior_draws


def compiled_reason() -> str:
    """Why the compiled posterior cannot run here (empty when it can)."""
    try:
        _kernel()
    except (ImportError, AttributeError, OSError, ValueError) as e:
        return f"numba is not available ({e}); pip install 'handmodel[fast]'"
    return ""


def resolve(solver: str) -> str:
    """``"compiled"`` or ``"reference"``: what the ``solver`` option runs here.

    Raises:
        ParameterError: Unknown solver.
        OptionalDependencyError: ``"compiled"`` without numba.
    """
    from .relaxed_solver import choose_solver

    return choose_solver(solver, compiled_reason)


@dataclass(frozen=True)
class Hypotheses:
    """A prior's hypotheses as the kernels take them (H hypotheses, at most 3 forces).

    Attributes:
        k: (H,) number of touching phalanges.
        index: (H, 3, 3) basis columns of each force's column: ``phalanx``, ``m +
            phalanx``, ``2 m + phalanx`` (``Na``, ``Nb``, ``T`` of the phalanx).
        weight: (H, 3, 3) their weights ``(1 - u, u, gamma)``.
        variance: (H, 3) prior variance of each normal force [N^2] (1 where unused).
        log_prior: (H,) log prior probability.
        groups: (G + 1,) offsets of the groups of equal ``k``.
        member: (H, 3) phalanx of each force.
        mask: (H,) contact subset (bit mask).
    """

    k: np.ndarray
    index: np.ndarray
    weight: np.ndarray
    variance: np.ndarray
    log_prior: np.ndarray
    groups: np.ndarray
    member: np.ndarray
    mask: np.ndarray

    def __post_init__(self) -> None:
        H = len(self.k)
        if self.index.shape[:2] != (H, 3) or self.weight.shape != self.index.shape:
            raise ParameterError("Hypotheses: index and weight must be (H, 3, T) alike")
        if not np.all(self.variance > 0):
            raise ParameterError("Hypotheses.variance must be > 0 [N^2]")

    def kernel_tuple(self) -> tuple:
        return (
            self.k,
            self.index,
            self.weight,
            self.variance,
            self.log_prior,
            self.groups,
            self.member,
            self.mask,
        )


def hypothesis_arrays(prior: ContactPrior) -> Hypotheses:
    """The hypotheses of ``prior`` (the same, in the same groups, as the NumPy path's:
    :func:`handmodel.estimation._hypotheses.groups`)."""
    key = _Key(prior)
    hit = _ARRAYS.get(key)
    if hit is None:
        hit = _ARRAYS[key] = _build(prior)
        if len(_ARRAYS) > 16:
            _ARRAYS.pop(next(iter(_ARRAYS)))
    return hit


_ARRAYS: dict = {}


def _build(prior: ContactPrior) -> Hypotheses:
    m = prior.phalanges
    ks, idx, wts, var, logp, member, mask, groups = [], [], [], [], [], [], [], [0]
    for g in hypothesis_groups(prior):
        H, k = g.members.shape
        i3 = np.zeros((H, 3, 3), np.int64)
        w3 = np.zeros((H, 3, 3))
        v3 = np.ones((H, 3))
        mem = np.zeros((H, 3), np.int64)
        if k:
            u, gam = g.u, g.gamma
            i3[:, :k] = np.stack([g.members, m + g.members, 2 * m + g.members], axis=-1)
            w3[:, :k] = np.stack([1.0 - u, u, gam], axis=-1)
            v3[:, :k] = g.scale**2
            mem[:, :k] = g.members
        ks.append(np.full(H, k, np.int64))
        idx.append(i3)
        wts.append(w3)
        var.append(v3)
        logp.append(g.log_prior)
        member.append(mem)
        mask.append(g.mask.astype(np.int64))
        groups.append(groups[-1] + H)
    cat = np.concatenate
    return Hypotheses(
        cat(ks),
        cat(idx),
        cat(wts),
        cat(var),
        cat(logp).astype(float),
        np.array(groups, np.int64),
        cat(member),
        cat(mask),
    )


def kernel_options(draws: int, top: int, seed: int, level: float, point: str) -> tuple:
    """The kernels' options: draws, top, seed, the interval's quantiles and the point
    estimate's code (:data:`handmodel.estimation._point_kernel.CODES`)."""
    from ._point_kernel import CODES

    lo, hi = (1 - level) / 2, (1 + level) / 2
    return (float(draws), float(top), float(seed), lo, hi, float(CODES[point]))


def compiled_posterior(
    cols: SurfaceColumns,
    tau: np.ndarray,
    prior: ContactPrior,
    noise: TorqueNoise,
    *,
    level: float = 0.9,
    draws: int = 200,
    top: int = 48,
    seed: int = 0,
    point: str = "mean",
    threads: bool = True,
) -> Posterior:
    """:func:`~handmodel.estimation.posterior.contact_posterior`, compiled (same
    arguments; ``threads``: blocks of samples on numba's threads). Every point estimate
    is computed from each sample's draws inside the kernel
    (:mod:`handmodel.estimation._point_kernel`: the algorithms of
    :func:`handmodel.estimation._point.point_estimate`).

    Raises:
        ParameterError: A prior for another number of phalanges, or bad options.
        OptionalDependencyError: numba is not installed.
    """
    _check_options(level, draws, point)
    _check(cols, tau, prior, noise)
    if compiled_reason():
        raise OptionalDependencyError("numba", "fast", "the compiled posterior")
    kern = _kernel()
    hyp = hypothesis_arrays(prior)
    tau = np.ascontiguousarray(tau, dtype=float)
    N, n = tau.shape
    m = prior.phalanges
    basis = np.ascontiguousarray(np.concatenate([cols.Na, cols.Nb, cols.T], axis=2), float)
    comps = noise.components(n)
    std = np.ascontiguousarray(np.stack([c[0] for c in comps]), float)
    logw = np.array([c[1] for c in comps])
    outs = (
        np.zeros((N, m)),
        np.zeros((N, m)),
        np.zeros((N, 3 * m)),
        np.zeros((N, m, 2)),
        np.zeros((N, 2**m)),
        np.zeros(N),
        np.zeros(N),
    )
    opts = kernel_options(draws, top, seed, level, point)
    run = kern.run_parallel if threads and N > kern.BLOCK else kern.run_serial
    run(basis, tau, hyp.kernel_tuple(), std, logw, opts, outs)
    forces, tangential, mom, interval, subsets, logz, mass = outs
    moments = np.moveaxis(mom.reshape(N, 3, m), 1, 2)
    masks = np.arange(2**m)
    probability = np.stack([subsets[:, (masks >> j) & 1 == 1].sum(axis=1) for j in range(m)], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = moments[..., 0] + moments[..., 1]  # E[n (1 - u)] + E[n u]: the mean force
        location = np.where(total > 0, moments[..., 1] / total, np.nan)
    return Posterior(
        forces=forces,
        tangential=tangential,
        location=location,
        probability=np.clip(probability, 0.0, 1.0),
        interval=interval,
        level=float(level),
        subsets=subsets,
        log_evidence=logz,
        moments=moments,
        draw_mass=mass,
        point=point,
    )
