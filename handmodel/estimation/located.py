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

Use it through ``ContactEstimator(finger, ..., method="located", friction=mu)``.
"""

from __future__ import annotations

import itertools

import numpy as np

from ..exceptions import ParameterError
from .relaxed import LEVELS, RelaxedSolution, SurfaceColumns, assemble, fit_model

__all__ = ["CRITERIA", "contact_models", "solve_located"]

#: Model-selection criteria of :func:`solve_located`.
CRITERIA = ("parameters", "contacts")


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
    options = [None, *levels]
    models = list(itertools.product(options, repeat=m))

    def cost(model):
        return sum(LEVELS[lv] for lv in model if lv is not None)

    def key(model):
        count = sum(lv is not None for lv in model)
        return (cost(model),) if criterion == "parameters" else (count, cost(model))

    groups: dict[tuple, list[tuple]] = {}
    for model in sorted(models, key=key):
        groups.setdefault(key(model), []).append(model)
    return list(groups.values())


def solve_located(
    cols: SurfaceColumns,
    tau: np.ndarray,
    mu: float = 0.0,
    *,
    tolerance: float = 1e-6,
    criterion: str = "parameters",
    scale=None,
) -> RelaxedSolution:
    """Detect the phalanges in contact, locate each contact and estimate its force.

    Args:
        cols: The phalanges' surface columns at the samples' postures.
        tau: (N, n) generalised force to explain [N m].
        mu: Friction coefficient (0: normal forces only).
        tolerance: Relative torque residual under which a model explains a sample.
        criterion: ``"parameters"`` (default) or ``"contacts"``.
        scale: (N,) torque scale [N m] the tolerance is also relative to (default 0).

    Returns:
        Forces, tangential forces, locations ``u`` and the chosen levels per phalanx.
    """
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ParameterError(f"tolerance must be >= 0, got {tolerance}")
    N, m = tau.shape[0], cols.Na.shape[2]
    groups = contact_models(m, mu, criterion)
    top = (
        groups[-1][-1]
        if criterion == "parameters"
        else max(
            (mdl for g in groups for mdl in g), key=lambda mdl: sum(LEVELS[x] for x in mdl if x)
        )
    )
    wrench = np.zeros((N, m, 3))
    residual = np.zeros_like(tau)
    levels = np.full((N, m), "", dtype=object)
    scale = np.zeros(N) if scale is None else np.broadcast_to(np.asarray(scale, float), (N,))
    for s in range(N):
        limit = tolerance * max(np.linalg.norm(tau[s]), scale[s]) + 1e-12
        chosen = None
        # the most relaxed model contains every other: if it cannot explain the sample,
        # none can, and its least-squares fit is the answer
        w, r, pen = fit_model(cols, s, tau[s], top, mu)
        if np.linalg.norm(r) > limit:
            chosen = (top, w, pen, float(np.linalg.norm(r)), r)
        for group in [] if chosen is not None else groups:
            best = None
            for model in group:
                w, r, pen = fit_model(cols, s, tau[s], model, mu, limit)
                rn = float(np.linalg.norm(r))
                if rn <= limit and (best is None or (pen, rn) < (best[2], best[3])):
                    best = (model, w, pen, rn, r)
            if best is not None:
                chosen = best
                break
        if chosen is None:  # only by round-off: the top model fitted above
            chosen = (top, w, pen, float(np.linalg.norm(r)), r)
        model, wrench[s], _, _, residual[s] = chosen
        levels[s] = ["" if lv is None else lv for lv in model]
    return assemble(cols, wrench, residual, levels)
