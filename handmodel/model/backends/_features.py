"""Private: the trigonometric features of a planar chain, by angle addition.

A planar chain (:mod:`handmodel.model.backends.planar`) evaluates every output as a
product of the feature vector ``F = [1, cos(phi_1..L), sin(phi_1..L)]`` with a
coefficient matrix, ``phi_l = Phi_l q`` the rotation angle of level ``l`` about the
flexion axis [rad]. Each level is its parent level turned by an increment
``Phi_l - Phi_parent``; :class:`Features` builds the cosines and sines of the levels from
those of the distinct increments (for a SoftHand finger, of its three coordinates) by
angle addition, or, for a few samples, one cosine and sine per level.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Up to this many samples the features are one cosine and sine per level; above, the
#: cosines and sines of the increments composed by angle addition (fewer trigonometric
#: evaluations per sample, more calls).
_DIRECT = 16


class Features:
    """The features ``[1, cos(Phi q), sin(Phi q)]`` of a tree of rotation levels.

    Args:
        levels: (L, n) rows ``Phi``: each level's rotation angle as a linear function of
            the coordinates ``q`` [rad/rad].
        parents: Per level, the level of the body it turns from (0: the base).

    Attributes:
        levels: (L, n) the rows ``Phi``, contiguous floats.
        n: Number of coordinates.
        L: Number of levels; ``K = 1 + 2 L`` features.
        parents: Per level, its parent level (0: the base).
        increments: (I, n) the distinct rows ``Phi_level - Phi_parent``.
        steps: Per level ``(level, parent, increment index)``, base to tip: the order
            the angle addition runs in.
    """

    def __init__(self, levels: np.ndarray, parents: Sequence[int]) -> None:
        self.levels = np.ascontiguousarray(levels, dtype=float)
        self.n = self.levels.shape[1]
        self.L = self.levels.shape[0]
        self.K = 1 + 2 * self.L
        self.parents = [int(p) for p in parents]
        incs: list[tuple] = []
        self.steps: list[tuple[int, int, int]] = []
        for lvl in range(1, self.L + 1):
            p = self.parents[lvl - 1]
            row = self.levels[lvl - 1] - (self.levels[p - 1] if p else 0.0)
            key = tuple(row)
            if key not in incs:
                incs.append(key)
            self.steps.append((lvl, p, incs.index(key)))
        self.increments = np.ascontiguousarray(np.array(incs, float).reshape(len(incs), self.n))

    def __call__(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(K, C) features of a (C, n) chunk ``q`` [rad], feature-major; ``out`` a
        (K, C) buffer to fill (reused when its shape fits)."""
        C, L = len(q), self.L
        if out is None or out.shape[1] != C:
            out = np.empty((self.K, C))
        out[0] = 1.0
        if not L:
            return out
        if C <= _DIRECT:  # few samples: fewer calls with one cosine per level
            phi = self.levels @ q.T  # (L, C)
            np.cos(phi, out=out[1 : 1 + L])
            np.sin(phi, out=out[1 + L :])
            return out
        inc = self.increments @ q.T  # (I, C)
        ci, si = np.cos(inc), np.sin(inc)
        tmp = np.empty(C)
        for lvl, p, k in self.steps:
            c, s = out[lvl], out[L + lvl]
            if p == 0:
                c[:] = ci[k]
                s[:] = si[k]
                continue
            cp, sp = out[p], out[L + p]
            np.multiply(cp, ci[k], out=c)
            np.multiply(sp, si[k], out=tmp)
            c -= tmp
            np.multiply(sp, ci[k], out=s)
            np.multiply(cp, si[k], out=tmp)
            s += tmp
        return out
