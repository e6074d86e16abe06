"""Which solver runs the relaxed estimators, and the compiled one's entry points.

``friction_cone`` and ``located`` (:mod:`handmodel.estimation.friction`,
:mod:`handmodel.estimation.located`) solve, per sample, small lexicographic
non-negative least squares: ``n`` torques, at most four generators per phalanx. Two
solvers compute the same thing:

* ``"reference"``: the NumPy/SciPy path of :mod:`handmodel.estimation.relaxed`
  (``scipy.optimize.nnls``, SVD and QR per model and sample);
* ``"compiled"``: the same algorithm (with exact shortcuts and checked warm starts
  from the previous sample, see :mod:`handmodel.estimation._relaxed_kernel`), compiled
  by numba
  (:mod:`handmodel.estimation._relaxed_kernel` and its algebra and batch modules:
  Lawson-Hanson NNLS, Gram-Schmidt null
  spaces and the least-distance program of the second stage on preallocated scratch
  arrays), samples in blocks on numba's threads. Needs ``pip install 'handmodel[fast]'``.

``"auto"`` (the default of the methods' ``solver`` option) is the compiled solver
when numba is installed, else the reference. Both return the unique second-stage
minimiser, so they agree to round-off: ``tests/test_relaxed_kernel.py`` compares them
on random and on shipped designs' cases (forces within 1e-9 N) and checks the KKT
conditions of both independently. Where the two would pick different contact models
of ``located`` on a tie (equal penalty and residual to round-off) the forces agree
and the ``levels`` may differ.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..exceptions import OptionalDependencyError, ParameterError, SolverError

__all__ = ["SOLVERS", "check_solver", "compiled_reason", "resolve_solver"]

#: Values of the ``solver`` option of ``friction_cone`` and ``located``.
SOLVERS = ("auto", "compiled", "reference")

#: Level codes of the compiled kernel.
_CODES = {None: 0, "fixed": 1, "friction": 2, "located": 3, "free": 4}
_NAMES = np.array(["", "fixed", "friction", "located", "free"], dtype=object)


def check_solver(value) -> str:
    """One of :data:`SOLVERS`."""
    if value not in SOLVERS:
        raise ParameterError(f"unknown solver {value!r}; choose one of {', '.join(SOLVERS)}")
    return value


def _kernel():
    from . import _relaxed_batch

    return _relaxed_batch


def compiled_reason() -> str:
    """Why the compiled solver cannot run (empty when it can)."""
    try:
        _kernel()
    except ImportError as e:
        return f"numba is not available ({e}); pip install 'handmodel[fast]'"
    return ""


def resolve_solver(solver: str) -> str:
    """``"compiled"`` or ``"reference"``: what ``solver`` runs here.

    Raises:
        ParameterError: Unknown solver.
        OptionalDependencyError: ``"compiled"`` without numba.
    """
    return choose_solver(solver, compiled_reason)


def choose_solver(solver: str, reason: Callable[[], str]) -> str:
    """``"compiled"`` or ``"reference"``: what ``solver`` runs, given ``reason()`` (why
    the compiled path cannot run here; empty when it can).

    Raises:
        ParameterError: Unknown solver.
        OptionalDependencyError: ``"compiled"`` without numba.
    """
    check_solver(solver)
    if solver == "reference":
        return solver
    why = reason()
    if why and solver == "compiled":
        raise OptionalDependencyError("numba", "fast", "solver='compiled'")
    return "reference" if why else "compiled"


def _full_rank(anchor: np.ndarray, mu: float) -> np.ndarray:
    """(m, 5): whether each level's wrench map has full rank at each phalanx (it has
    no null rows, as :func:`handmodel.estimation.relaxed._null_rows` decides)."""
    from .relaxed import _null_rows

    out = np.ones((len(anchor), 5), bool)
    for k, us in enumerate(anchor):
        fr = np.array([[1.0, 1.0], [mu, -mu], [us, us]])
        fe = np.array([[1.0, 1.0, 1.0, 1.0], [mu, -mu, mu, -mu], [0.0, 0.0, 1.0, 1.0]])
        out[k, 2] = len(_null_rows(fr)) == 0
        out[k, 4] = len(_null_rows(fe)) == 1
    return out


def _run(cols, tau, mu, models, starts, top, limits, threads: bool, warm: bool):
    k = _kernel()
    N, n = tau.shape
    m = cols.Na.shape[2]
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (cols.Na, cols.Nb, cols.T)]
    fixed = np.ascontiguousarray(cols.fixed, dtype=float)
    wrench = np.zeros((N, m, 3))
    residual = np.zeros((N, n))
    chosen = np.zeros(N, np.int64)
    status = np.zeros(N, np.int64)
    run = k.run_parallel if threads and N > k.BLOCK else k.run_serial
    run(
        *arrays,
        fixed,
        np.ascontiguousarray(tau, dtype=float),
        models,
        starts,
        top,
        np.ascontiguousarray(cols.anchor, dtype=float),
        float(mu),
        _full_rank(cols.anchor, mu),
        limits,
        wrench,
        residual,
        chosen,
        status,
        bool(warm),
    )
    bad = np.flatnonzero(status != k.OK)
    if len(bad):
        raise SolverError(
            f"non-negative least squares did not converge at sample {int(bad[0])} "
            f"({len(bad)} samples); solver='reference' runs SciPy's"
        )
    return wrench, residual, chosen


def friction_cone(cols, tau: np.ndarray, mu: float, *, threads: bool = True, warm: bool = True):
    """Compiled :func:`handmodel.estimation.friction.solve_friction_cone`.

    Args:
        threads: Blocks of samples on numba's threads.
        warm: Start each sample's stage 1 from the previous sample's passive set (within
            a block of :data:`~handmodel.estimation._relaxed_batch.BLOCK` samples),
            checked by the KKT conditions; the results are those of the cold solve.
    """
    from .relaxed import assemble

    N, m = tau.shape[0], cols.Na.shape[2]
    models = np.full((1, m), _CODES["friction"], np.int64)
    wrench, residual, _ = _run(
        cols, tau, mu, models, np.zeros(0, np.int64), 0, np.zeros(N), threads, warm
    )
    return assemble(cols, wrench, residual, np.full((N, m), "friction", dtype=object))


def located(cols, tau, mu, groups, top, limits, *, threads: bool = True, warm: bool = True):
    """Compiled model selection of :func:`handmodel.estimation.located.solve_located`.

    Args:
        groups: The candidate models in the order they are tried
            (:func:`handmodel.estimation.located.contact_models`).
        top: The most relaxed model.
        limits: (N,) residual under which a model explains each sample [N m].
        threads, warm: As :func:`friction_cone` (every candidate model starts from its
            own passive set at the previous sample).
    """
    from .relaxed import assemble

    flat = [model for group in groups for model in group]
    models = np.array([[_CODES[lv] for lv in model] for model in flat], np.int64)
    starts = np.cumsum([0] + [len(g) for g in groups]).astype(np.int64)
    wrench, residual, chosen = _run(
        cols, tau, mu, models, starts, flat.index(tuple(top)), limits, threads, warm
    )
    return assemble(cols, wrench, residual, _NAMES[models[chosen]])
