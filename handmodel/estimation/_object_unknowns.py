"""Shared by the object-balance estimators: one finger's unknowns, the fingers' inputs."""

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


def finger_coordinates(estimators, hand, q) -> dict:
    """``{finger: q_f}`` from ``{finger: q_f}`` (every finger, no other) or, with a
    ``Hand``, the hand's vector.

    Raises:
        UnknownNameError: ``q`` names a finger the estimators do not have, or misses one.
        InputError: A vector without a Hand.
    """
    from collections.abc import Mapping

    from ..exceptions import InputError, UnknownNameError

    if isinstance(q, Mapping):
        for k in q:
            if k not in estimators:
                raise UnknownNameError("finger", k, estimators, "in q")
        for k in estimators:
            if k not in q:
                raise UnknownNameError("finger", k, q, "q needs every finger")
        return dict(q)
    if hand is not None:
        return hand.finger_coordinates(q)
    raise InputError("q must be {finger: q_f} (the estimator has no Hand)", "q")


def split_columns(columns, values) -> dict:
    """``{finger: values[..., its columns]}`` for ``(finger, link)`` columns."""
    arr = np.asarray(values)
    out: dict[str, list[int]] = {}
    for j, (k, _) in enumerate(columns):
        out.setdefault(k, []).append(j)
    return {k: arr[..., idx] for k, idx in out.items()}
