"""One finger's unknowns in the object's balance (:mod:`.object_balance`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .estimator import ContactEstimator
    from .problem import EstimationProblem


def finger_unknowns(estimator: ContactEstimator, p: EstimationProblem, friction: float | None):
    """One finger's unknowns: torque columns (N, n, p) [m], force vectors on the
    object per unit unknown (N, p, 3), their points (N, p, 3) [m], and the (m, p)
    maps to normal and tangential forces.

    ``friction=None``: the problem's own contacts, one normal force per phalanx;
    ``friction=mu``: the two edges ``n +- mu t`` of each phalanx's planar friction
    cone at the paper's point on its palmar surface.
    """
    m_f = p.A.shape[2]
    if friction is None:
        return p.A, p.directions, p.points, np.eye(m_f), np.zeros((m_f, m_f))
    from .relaxed import surface_columns

    mu = friction
    sc = surface_columns(estimator.finger, p.q, estimator.surfaces, p.A)
    us = sc.anchor[None, None, :]
    Ns = (1 - us) * sc.Na + us * sc.Nb  # (N, n, m)
    cols = np.stack([Ns + mu * sc.T, Ns - mu * sc.T], axis=-1).reshape(*Ns.shape[:2], -1)
    vec = np.stack([sc.normals + mu * sc.tangents, sc.normals - mu * sc.tangents], axis=2)
    pts = sc.a + sc.anchor[None, :, None] * (sc.b - sc.a)
    pts = np.repeat(pts, 2, axis=1)
    wn = np.kron(np.eye(m_f), [[1.0, 1.0]])
    wt = np.kron(np.eye(m_f), [[mu, -mu]])
    return cols, vec.reshape(len(p.q), -1, 3), pts, wn, wt
