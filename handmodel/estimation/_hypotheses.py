"""The contact hypotheses of a :class:`~handmodel.estimation.prior.ContactPrior`, by size.

A hypothesis is a set of ``k`` touching phalanges and, for each, a position ``u`` on its
palmar segment, a tangential-to-normal ratio and the half-normal scale of its normal
force [N], with a prior probability. For a touching subset the prior gives joint
candidates for (:attr:`ContactPrior.joint`), its hypotheses are those candidates;
for the others, the product of the per-phalanx position and ratio grids
(``locations``, ``ratios``), with the force scales of ``scales``.
Used by :mod:`handmodel.estimation.posterior`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .prior import ContactPrior


@dataclass(frozen=True)
class Group:
    """The hypotheses with ``k`` touching phalanges (H of them)."""

    k: int
    members: np.ndarray  # (H, k) phalanx indices, increasing
    u: np.ndarray  # (H, k) positions on the palmar segments [-]
    gamma: np.ndarray  # (H, k) tangential-to-normal ratios [-]
    scale: np.ndarray  # (H, k) half-normal scales of the normal forces [N]
    log_prior: np.ndarray  # (H,)
    mask: np.ndarray  # (H,) subset bit mask


def groups(prior: ContactPrior) -> tuple[Group, ...]:
    """The prior's hypotheses, grouped by their number of touching phalanges (0-3)."""
    return _cached(_Key(prior))


class _Key:
    """Hashes a prior by its content (priors compare by identity)."""

    def __init__(self, prior: ContactPrior) -> None:
        self.prior = prior
        parts: list[object] = [
            prior.subsets.tobytes(),
            prior.locations.tobytes(),
            prior.locations.shape,
            prior.location_weights.tobytes(),
            prior.ratios.tobytes(),
            prior.ratios.shape,
            prior.ratio_weights.tobytes(),
            prior.force_scale.tobytes(),
            None if prior.subset_force_scale is None else prior.subset_force_scale.tobytes(),
        ]
        for c in prior.joint or ():
            parts += [c.mask, c.locations.tobytes(), c.ratios.tobytes(), c.weights.tobytes()]
            parts.append(c.force_scale.tobytes())
        self.key = tuple(parts)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, _Key) and self.key == other.key


@lru_cache(maxsize=16)
def _cached(key: _Key) -> tuple[Group, ...]:
    prior = key.prior
    m = prior.phalanges
    joint = {c.mask: c for c in prior.joint or ()}
    L, R = prior.locations.shape[1], prior.ratios.shape[1]
    out = []
    for k in range(4):
        mem, uu, gg, ss, lp, mk = [], [], [], [], [], []
        for combo in itertools.combinations(range(m), k):
            mask = sum(1 << j for j in combo)
            if prior.subsets[mask] <= 0:
                continue
            base = math.log(prior.subsets[mask])
            if k and mask in joint:
                c = joint[mask]
                for i in range(len(c.weights)):
                    if c.weights[i] <= 0:
                        continue
                    mem.append(combo)
                    uu.append(c.locations[i])
                    gg.append(c.ratios[i])
                    ss.append(c.force_scale[i])
                    lp.append(base + math.log(c.weights[i]))
                    mk.append(mask)
                continue
            scale = prior.scales(np.array([mask]), np.array([combo], int).reshape(1, k))[0]
            for choice in itertools.product(range(L * R), repeat=k):
                li = [c // R for c in choice]
                ri = [c % R for c in choice]
                w = base + sum(
                    math.log(max(prior.location_weights[j, a], 1e-300))
                    + math.log(max(prior.ratio_weights[j, b], 1e-300))
                    for j, a, b in zip(combo, li, ri)
                )
                mem.append(combo)
                uu.append([prior.locations[j, a] for j, a in zip(combo, li)])
                gg.append([prior.ratios[j, b] for j, b in zip(combo, ri)])
                ss.append(scale)
                lp.append(w)
                mk.append(mask)
        if mem:
            H = len(mem)
            out.append(
                Group(
                    k,
                    np.array(mem, int).reshape(H, k),
                    np.array(uu, float).reshape(H, k),
                    np.array(gg, float).reshape(H, k),
                    np.array(ss, float).reshape(H, k),
                    np.array(lp),
                    np.array(mk, int),
                )
            )
    return tuple(out)
