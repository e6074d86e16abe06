"""Private: the palmar-surface columns of a planar finger as products of its features.

:func:`handmodel.estimation.relaxed.surface_columns` evaluates the phalanges' frames and
Jacobians and contracts them per sample. On a finger compiled to a planar chain
(:class:`~handmodel.model.backends.planar.PlanarChain`) every column is instead a fixed
linear map of the chain's trigonometric features ``[1, cos(Phi q), sin(Phi q)]``: the
chain's own contact matrices (:meth:`PlanarChain.contact_matrices`) for the segment
ends with the palmar normal (``Na``, ``Nb``) and for the segment start with the tangent
(``T``), and the points and unit vectors for the results. One matrix product per chunk
of samples then gives all of them; they equal the per-sample contraction to round-off
(``tests/test_relaxed_kernel.py``).
"""

from __future__ import annotations

import weakref

import numpy as np

from ..model.backends.planar import PlanarChain
from .relaxed import SurfaceColumns, surface_columns

#: Samples per matrix product (bounds the temporary features).
CHUNK = 8192

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class PlanarColumns:
    """Coefficient matrices of the surface columns of one finger and its surfaces."""

    def __init__(self, finger, surfaces) -> None:
        chain = finger.backend
        self.chain, self.n, self.m = chain, finger.n, finger.m
        a = np.array([s.start for s in surfaces], float)
        b = np.array([s.end for s in surfaces], float)
        nrm = np.array([s.normal for s in surfaces], float)
        tan = np.array([s.tangent for s in surfaces], float)
        ma = dict(chain.contact_matrices(a, nrm))
        mb = dict(chain.contact_matrices(b, nrm))
        mt = dict(chain.contact_matrices(a, tan))
        # the chain caches one contact pair: leave it holding the finger's own
        chain.contact_matrices(finger.contact_points_local, finger.contact_directions_local)
        blocks = [ma["A"], mb["A"], mt["A"], ma["points"], mb["points"]]
        blocks += [ma["directions"], mt["directions"]]
        self.M = np.ascontiguousarray(np.concatenate(blocks, axis=1))
        self.anchor = np.array([s.anchor for s in surfaces])

    def __call__(self, q: np.ndarray, fixed: np.ndarray) -> SurfaceColumns:
        N, n, m = len(q), self.n, self.m
        nm = n * m
        out = np.empty((N, self.M.shape[1]))
        F = None
        for s in range(0, N, CHUNK):
            e = min(N, s + CHUNK)
            F = self.chain.features(q[s:e], F)
            np.dot(F.T, self.M, out=out[s:e])

        def cmap(k):
            o = 4 * nm * k
            J = out[:, o : o + 2 * nm]
            D = out[:, o + 2 * nm : o + 4 * nm]
            return (J[:, :nm] * D[:, :nm] + J[:, nm:] * D[:, nm:]).reshape(N, n, m)

        o = 12 * nm
        vec = out[:, o:].reshape(N, 4, m, 3)
        return SurfaceColumns(
            Na=cmap(0),
            Nb=cmap(1),
            T=cmap(2),
            fixed=fixed,
            a=vec[:, 0],
            b=vec[:, 1],
            normals=vec[:, 2],
            tangents=vec[:, 3],
            anchor=self.anchor,
        )


def columns(estimator, q: np.ndarray, fixed: np.ndarray) -> SurfaceColumns:
    """The surface columns of the estimator's finger at postures ``q`` (N, n) [rad]:
    :class:`PlanarColumns` on a planar chain, else
    :func:`~handmodel.estimation.relaxed.surface_columns`."""
    finger, surfaces = estimator.finger, estimator.surfaces
    if not isinstance(finger.backend, PlanarChain):
        return surface_columns(finger, q, surfaces, fixed)
    hit = _CACHE.get(estimator)
    if hit is None or hit[0] is not surfaces:
        hit = (surfaces, PlanarColumns(finger, surfaces))
        _CACHE[estimator] = hit
    return hit[1](q, fixed)
