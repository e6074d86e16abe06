"""The point estimate of the ``"auto"`` posterior from its draws
(:mod:`handmodel.estimation.posterior`).

* ``"mean"``: the posterior mean of the normal and tangential forces (the estimate of
  least expected squared error);
* ``"median"``: their posterior medians, phalanx by phalanx and component by component;
* ``"geomedian"``: the geometric (spatial) median of the stacked force vectors
  ``(n_1 .. n_m, t_1 .. t_m)`` [N]: the estimate of least expected Euclidean error
  ``E |F_hat - F|``, i.e. of least expected relative error (21) at a given size, by
  Weiszfeld's iterations from the component-wise median. Normal and tangential directions being
  orthonormal, the norm of that stack is the norm of the in-plane force vectors.

The mean is what the moments (and so the mean torque) are of; on a multimodal
posterior (several explanations of one sample) the medians sit in the heavier mode
rather than between the modes.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError

#: The point estimates :func:`point_estimate` computes.
POINTS = ("mean", "median", "geomedian")
#: Weiszfeld iterations of the geometric median (at most), and its stopping step [N]
#: (a tenth of a millinewton: the draws' own Monte Carlo error is larger).
_ITERATIONS = 100
_STEP = 1e-4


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
    todo = np.arange(len(x))
    for _ in range(_ITERATIONS):  # only the samples not converged yet
        xs = x[todo]
        d = xs - y[todo, None, :]
        w = 1.0 / np.sqrt(np.maximum(np.einsum("nsk,nsk->ns", d, d), 1e-24))
        new = np.einsum("ns,nsk->nk", w, xs) / w.sum(axis=1)[:, None]
        step = np.abs(new - y[todo]).max(axis=1)
        y[todo] = new
        todo = todo[step >= _STEP]
        if not len(todo):
            break
    return y[:, :m], y[:, m:]
