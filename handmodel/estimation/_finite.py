"""Private helpers: solve only the samples whose problem is finite, flag the others.

A finite but huge input (``q = 1e308`` rad, a tendon force of ``1e300`` N) can make the
contact map or the torques overflow to inf or NaN. Such samples are not given to the
method (whose linear algebra would raise); their forces are NaN and the estimator marks
them invalid. An empty batch is solved as a one-sample problem cut to zero rows, so that
every method returns arrays (and details) of the right shapes and types.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from .methods.method import Solution

if TYPE_CHECKING:
    from .estimator import ContactEstimator
    from .problem import EstimationProblem


def finite_rows(problem: EstimationProblem) -> np.ndarray:
    """(N,) the samples whose contact map, torques and contact frames are all finite."""

    def ok(a: np.ndarray) -> np.ndarray:
        return np.all(np.isfinite(a), axis=tuple(range(1, a.ndim)))

    return ok(problem.A) & ok(problem.tau) & ok(problem.points) & ok(problem.directions)


def _take(value, rows: np.ndarray):
    """Rows ``rows`` of every per-sample array of a problem or a solution."""
    if isinstance(value, np.ndarray):
        return value[rows]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {
            f.name: _take(getattr(value, f.name), rows)
            for f in dataclasses.fields(value)
            if isinstance(getattr(value, f.name), np.ndarray) or _is_instance(value, f.name)
        }
        return dataclasses.replace(value, **fields)
    return value


def _is_instance(value, name: str) -> bool:
    v = getattr(value, name)
    return dataclasses.is_dataclass(v) and not isinstance(v, type)


def _fill(dtype: np.dtype):
    """The value a flagged sample gets: NaN, False, 0 or an empty string."""
    if dtype.kind == "f":
        return np.nan
    if dtype.kind == "b":
        return False
    if dtype.kind in "iu":
        return 0
    return ""


def _scatter(value, rows: np.ndarray, N: int):
    """``value`` (per-sample arrays for the samples ``rows``) spread back to ``N`` samples."""
    if isinstance(value, np.ndarray):
        out = np.full((N, *value.shape[1:]), _fill(value.dtype), dtype=value.dtype)
        out[rows] = value
        return out
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {
            f.name: _scatter(getattr(value, f.name), rows, N)
            for f in dataclasses.fields(value)
            if isinstance(getattr(value, f.name), np.ndarray) or _is_instance(value, f.name)
        }
        return dataclasses.replace(value, **fields)
    return value


def solve_finite(
    problem: EstimationProblem, estimator: ContactEstimator, finite: np.ndarray
) -> Solution:
    """The method's solution for the ``finite`` samples, NaN forces for the others."""
    method = estimator._method
    rows = np.flatnonzero(finite)
    if len(rows):
        sol = method.solve(_take(problem, rows), estimator)
    else:  # no sample to solve: the shapes of a one-sample solution, cut to none
        n = estimator.finger.n
        dummy = estimator.build(np.zeros((1, n)), np.zeros(1))
        sol = _take(method.solve(dummy, estimator), np.zeros(0, dtype=int))
    return _scatter(sol, rows, problem.size)
