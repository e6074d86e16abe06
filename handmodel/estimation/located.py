"""Contact detection and location: the paper's H1* (midpoint) relaxed to H1.

When fewer phalanges touch than the finger has joints, the torques ``tau = r f - E - G``
carry more equations than the forces need, and the surplus locates the contacts. The
estimator selects a *contact model* - for every phalanx, whether it touches and how
much of the paper's hypotheses it keeps (:data:`handmodel.estimation.relaxed.LEVELS`):

===========  ===============================================  ==========
level        force on the phalanx                             parameters
===========  ===============================================  ==========
``fixed``    normal, at the paper's contact point (H1*, H2*)  1
``located``  normal, anywhere on the palmar segment (H1)      2
``friction`` inside the friction cone, at the paper's point   2
``free``     inside the cone, anywhere on the segment         3
===========  ===============================================  ==========

(``friction`` and ``free`` only with a friction coefficient ``mu > 0``). Each model is
fitted exactly (non-negative generators, :func:`handmodel.estimation.relaxed.lexicographic_nnls`:
least residual over the constraints ``lambda_n >= 0``, ``u in [0, 1]``,
``|lambda_t| <= mu lambda_n``, then least deviation from H1*/H2*).

**Selection criterion** (stated): a model *explains* the sample when its torque
residual is at most ``tolerance x max(|tau|, scale)`` (+ 1e-12 N m), ``scale`` being
the size of the torques the model is built from (the estimator passes ``|r f|``, the
tendon's generalised force, so that small torques left by model or sensor errors can be
explained by no contact at all). Models are tried in order of
their total number of parameters (``criterion="parameters"``, the default) or of their
number of contacts, then parameters (``criterion="contacts"``); the first group with a
model that explains the sample wins and, inside it, the model whose forces deviate
least from H1*/H2* (the penalty of :mod:`handmodel.estimation.relaxed`), then the smallest
residual. If no model explains it, the most relaxed model (every phalanx ``free`` or
``located``) is returned with its least-squares fit.

With the default criterion, forces that satisfy H1* and H2* are recovered exactly: no
model with fewer parameters explains generic torques, and among those with as many the
paper's has zero penalty. The ``"contacts"`` criterion prefers the sparsest explanation
(e.g. one frictional contact on the distal phalanx over three normal ones), which is
right when few phalanges touch, at the price of exactness on H1*/H2* cases that such a
sparse contact can mimic.

Use it through ``ContactEstimator(finger, ..., method="located", friction=mu)``
(:mod:`handmodel.estimation.methods.located`).
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np

from ..exceptions import ParameterError
from .relaxed import LEVELS, RelaxedSolution, SurfaceColumns, assemble, fit_model

__all__ = ["CRITERIA", "contact_models", "solve_located"]

#: Model-selection criteria (see the module docstring).
CRITERIA = ("parameters", "contacts")


class _Fit(NamedTuple):
    """One contact model fitted at one sample."""

    model: tuple
    wrench: np.ndarray  # (m, 3) (lambda_n, lambda_t, lambda_n u) per phalanx [N]
    penalty: float  # deviation from H1*/H2* [N^2]
    norm: float  # |residual| [N m]
    residual: np.ndarray  # (n,) [N m]


def _cost(model) -> int:
    """Number of free parameters of a contact model."""
    return sum(LEVELS[lv] for lv in model if lv is not None)


def contact_models(m: int, mu: float, criterion: str = "parameters") -> list[list[tuple]]:
    """Candidate contact models grouped in the order they are tried.

    Args:
        m: Number of phalanges.
        mu: Friction coefficient; ``0`` leaves out the frictional levels.
        criterion: ``"parameters"`` or ``"contacts"`` (see the module docstring).

    Returns:
        Groups of models; each model holds one level or ``None`` per phalanx.
    """
    if criterion not in CRITERIA:
        raise ParameterError(
            f"unknown criterion {criterion!r}; choose one of {', '.join(CRITERIA)}"
        )
    levels = ["fixed", "located"] + (["friction", "free"] if mu > 0 else [])
    if criterion == "contacts":
        # the most relaxed level contains the others: its least-penalty fit is theirs
        levels = levels[-1:]
    models = list(itertools.product([None, *levels], repeat=m))

    def key(model):
        count = sum(lv is not None for lv in model)
        return (_cost(model),) if criterion == "parameters" else (count, _cost(model))

    groups: dict[tuple, list[tuple]] = {}
    for model in sorted(models, key=key):
        groups.setdefault(key(model), []).append(model)
    return list(groups.values())


def _most_relaxed(groups: list[list[tuple]], criterion: str) -> tuple:
    """The model that contains every other (the most parameters)."""
    if criterion == "parameters":
        return groups[-1][-1]
    return max((model for group in groups for model in group), key=_cost)


def _fit(cols: SurfaceColumns, s: int, tau: np.ndarray, model, mu: float, limit=None) -> _Fit:
    wrench, residual, penalty = fit_model(cols, s, tau, model, mu, limit)
    return _Fit(model, wrench, penalty, float(np.linalg.norm(residual)), residual)


def _select(cols, s: int, tau: np.ndarray, groups, top: tuple, mu: float, limit: float) -> _Fit:
    """The first group's least-penalty model that explains ``tau`` within ``limit``."""
    # the most relaxed model contains every other: if it cannot explain the sample,
    # none can, and its least-squares fit is the answer
    relaxed = _fit(cols, s, tau, top, mu)
    if relaxed.norm > limit:
        return relaxed
    for group in groups:
        fits = [_fit(cols, s, tau, model, mu, limit) for model in group]
        explaining = [f for f in fits if f.norm <= limit]
        if explaining:
            return min(explaining, key=lambda f: (f.penalty, f.norm))
    return relaxed  # only by round-off: the top model fitted above


def solve_located(
    cols: SurfaceColumns,
    tau: np.ndarray,
    mu: float = 0.0,
    *,
    tolerance: float = 1e-6,
    criterion: str = "parameters",
    scale=None,
    solver: str = "auto",
    warm: bool = True,
) -> RelaxedSolution:
    """Detect the phalanges in contact, locate each contact and estimate its force.

    Args:
        cols: The phalanges' surface columns at the samples' postures.
        tau: (N, n) generalised force to explain [N m].
        mu: Friction coefficient (0: normal forces only).
        tolerance: Relative torque residual under which a model explains a sample.
        criterion: ``"parameters"`` (default) or ``"contacts"``.
        scale: (N,) torque scale [N m] the tolerance is also relative to (default 0).
        solver: ``"auto"``, ``"compiled"`` or ``"reference"``
            (:mod:`handmodel.estimation.relaxed_solver`); the results agree to round-off.
        warm: The compiled solver starts each sample from the previous sample's active
            sets (checked, the same results; ``False``: every sample from scratch).

    Returns:
        Forces, tangential forces, locations ``u`` and the chosen levels per phalanx.
    """
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ParameterError(f"tolerance must be >= 0, got {tolerance}")
    N, m = tau.shape[0], cols.Na.shape[2]
    groups = contact_models(m, mu, criterion)
    top = _most_relaxed(groups, criterion)
    wrench = np.zeros((N, m, 3))
    residual = np.zeros_like(tau)
    levels = np.full((N, m), "", dtype=object)
    scale = np.zeros(N) if scale is None else np.broadcast_to(np.asarray(scale, float), (N,))
    from .relaxed_solver import located, resolve_solver

    if resolve_solver(solver) == "compiled":
        limits = tolerance * np.maximum(np.linalg.norm(tau, axis=1), scale) + 1e-12
        return located(cols, tau, mu, groups, top, limits, warm=warm)
    for s in range(N):
        limit = tolerance * max(np.linalg.norm(tau[s]), scale[s]) + 1e-12
        fit = _select(cols, s, tau[s], groups, top, mu, limit)
        wrench[s], residual[s] = fit.wrench, fit.residual
        levels[s] = ["" if lv is None else lv for lv in fit.model]
    return assemble(cols, wrench, residual, levels)
