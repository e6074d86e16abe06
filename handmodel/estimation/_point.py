"""The point estimate of the ``"auto"`` posterior from its draws
(:mod:`handmodel.estimation.posterior`).

* ``"mean"``: the posterior mean of the normal and tangential forces (the estimate of
  least expected squared error);
* ``"median"``: their posterior medians, phalanx by phalanx and component by component;
* ``"geomedian"``: the geometric (spatial) median of the stacked force vectors
  ``(n_1 .. n_m, t_1 .. t_m)`` [N]: the estimate of least expected Euclidean error
  ``E |F_hat - F|``, i.e. of least expected relative error (21) at a given size, by
  Weiszfeld's iterations from the component-wise median. Normal and tangential directions being
  orthonormal, the norm of that stack is the norm of the in-plane force vectors;
* ``"relative"``: the estimate of least expected *relative* error
  ``E[|F_hat - F| / |F| ; |F| > c]`` (eq. (21) as the benchmarks score it, samples with
  ``|F| > c = 0.05 N`` only): the same expectation over the draws ``F_s`` is
  ``sum_s w_s |F_hat - F_s|`` with ``w_s = 1 / |F_s|`` where ``|F_s| > c`` (else 0), so
  the minimiser is the geometric median weighted by ``w_s``, by the weighted Weiszfeld
  iterations ``F_hat <- sum_s (w_s / d_s) F_s / sum_s (w_s / d_s)``,
  ``d_s = |F_hat - F_s|``. Small forces weigh more: it shrinks toward the explanations
  of the smaller force. Where no draw is above ``c`` it is the geometric median.

The mean is what the moments (and so the mean torque) are of; on a multimodal
posterior (several explanations of one sample) the medians sit in the heavier mode
rather than between the modes.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError

#: The point estimates :func:`point_estimate` computes.
POINTS = ("mean", "median", "geomedian", "relative")
#: Weiszfeld iterations of the geometric median (at most), and its stopping step [N]
#: (a tenth of a millinewton: the draws' own Monte Carlo error is larger).
_ITERATIONS = 100
_STEP = 1e-4
#: The size [N] of the stacked force below which ``"relative"`` gives a draw no weight
#: (the benchmarks' threshold of a scored sample).
RELATIVE_FLOOR = 0.05


def check_point(value) -> str:
    """``value`` if it names a point estimate (:data:`POINTS`).

    Raises:
        ParameterError: Another value.
    """
    if value not in POINTS:
        raise ParameterError(f"point must be one of {', '.join(POINTS)}; got {value!r}")
    return str(value)


def point_estimate(n: np.ndarray, t: np.ndarray, point: str) -> tuple[np.ndarray, np.ndarray]:
    """The normal and tangential forces (N, m) [N] of the draws ``n``, ``t`` (N, S, m) [N]."""
    check_point(point)
    if point == "mean":
        return n.mean(axis=1), t.mean(axis=1)
    if point == "median":
        return np.median(n, axis=1), np.median(t, axis=1)
    m = n.shape[2]
    x = np.concatenate([n, t], axis=-1)  # (N, S, 2m)
    y = np.concatenate([np.median(n, axis=1), np.median(t, axis=1)], axis=-1)
    weight = np.ones(x.shape[:2])
    if point == "relative":
        size = np.sqrt(np.einsum("nsk,nsk->ns", x, x))
        weight = np.where(size > RELATIVE_FLOOR, 1.0 / np.maximum(size, RELATIVE_FLOOR), 0.0)
        none = weight.sum(axis=1) <= 0
        weight[none] = 1.0  # no draw above the floor: the geometric median
    y = _weiszfeld(x, weight, y)
    return y[:, :m], y[:, m:]


def _weiszfeld(x: np.ndarray, weight: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The minimiser (N, K) of ``sum_s weight_s |y - x_s|`` per row of ``x`` (N, S, K),
    from ``y`` (N, K), by Weiszfeld's iterations (only the rows not converged yet)."""
    todo = np.arange(len(x))
    for _ in range(_ITERATIONS):
        xs = x[todo]
        d = xs - y[todo, None, :]
        w = weight[todo] / np.sqrt(np.maximum(np.einsum("nsk,nsk->ns", d, d), 1e-24))
        new = np.einsum("ns,nsk->nk", w, xs) / w.sum(axis=1)[:, None]
        step = np.abs(new - y[todo]).max(axis=1)
        y[todo] = new
        todo = todo[step >= _STEP]
        if not len(todo):
            break
    return y
