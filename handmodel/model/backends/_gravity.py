"""Private: a planar chain's gravity term, accumulated chunk by chunk.

A compiled :class:`~handmodel.model.backends.planar.PlanarChain` holds gravity as a
(K, 3, n) map ``G`` over its features ``F``: ``S^T g_full = sum_c g_c (F @ G[:, c, :])``
[N m] for gravity ``g`` [m/s^2] in the base frame (Pinocchio's sign, see
:mod:`handmodel.model.backends.planar`). :class:`Gravity` evaluates it for one gravity
vector (folded into the map once and kept by the chain for reuse) or one per sample.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .planar import PlanarChain


class Gravity:
    """Accumulates ``S^T g_full`` chunk by chunk (g one vector, or one per sample).

    Args:
        chain: The compiled chain (its gravity map and its cache of folded maps).
        g: (3,) or (N, 3) gravity in the base frame [m/s^2].
        N: Number of samples.
        chunk: The most samples a chunk holds (the size of the per-sample buffer).

    Attributes:
        out: (N, n) the generalised gravity [N m], filled by :meth:`chunk` or
            :meth:`take`.
        M: The map the features multiply: (K, n) folded with one ``g``, else (K, 3 n).

    Raises:
        FingerError: The chain's gravity is not compiled (``gravity_ok`` false).
    """

    def __init__(self, chain: PlanarChain, g: np.ndarray, N: int, chunk: int) -> None:
        G = chain.gravity_matrix  # raises if gravity is not compiled
        K, n = chain.K, chain.n
        self.g = np.asarray(g, float)
        self.out = np.empty((N, n))
        self.key = self.g.tobytes() if self.g.ndim == 1 else b""
        if self.g.ndim == 1:
            M = chain._gravity_maps.get(self.key)
            if M is None:  # one gravity vector: folded into the map, kept for reuse
                M = np.ascontiguousarray(np.einsum("kcn,c->kn", G, self.g))
                if len(chain._gravity_maps) > 16:
                    chain._gravity_maps.clear()
                chain._gravity_maps[self.key] = M
            self.M = M
        else:
            self.M = np.ascontiguousarray(G.reshape(K, 3 * n))
            self.H = np.empty((min(N, chunk), 3, n))

    def chunk(self, f: np.ndarray, s: int, e: int) -> None:
        """Evaluate samples ``s:e`` from their (C, K) features."""
        if self.g.ndim == 1:
            np.dot(f, self.M, out=self.out[s:e])
            return
        c = e - s
        H = self.H[:c]
        np.dot(f, self.M, out=H.reshape(c, -1))
        np.einsum("nc,nci->ni", self.g[s:e], H, out=self.out[s:e])

    def take(self, cols: np.ndarray, s: int, e: int) -> None:
        """Samples ``s:e`` from their product with :attr:`M`, (C, n) or (C, 3 n)."""
        if self.g.ndim == 1:
            self.out[s:e] = cols
        else:
            c = e - s
            np.einsum("nc,nci->ni", self.g[s:e], cols.reshape(c, 3, -1), out=self.out[s:e])
