"""Synthetic grasps of a free object through the model: contacts anywhere, in balance.

:func:`balanced_contacts` draws, for fingers at given postures, contact forces that
hold a free object of given mass at rest, and the torques they cause through the
model. Every force is one the phalanges exert on the object (the library's sign), in
the hand's base frame: on each touching phalanx ``k`` a normal force ``n_k > 0`` at
``u_k`` in [0, 1] on its palmar segment
(:func:`handmodel.estimation.relaxed.phalanx_surfaces`) plus a tangential one
``gamma_k n_k`` along the segment (toward the tip), ``|gamma_k| <= mu``. The forces are
drawn, the centre of mass put near the touching contacts' centroid (``center_offset``),
then the forces corrected to the nearest (least squares) that hold the object in
balance, force and moment (:func:`handmodel.estimation.held_object.object_rows`); draws
the contacts cannot balance, or whose corrected forces fall below ``min_force``, are
redrawn. The torques are ``tau_f = sum_k n_k (A_k(u_k) + gamma_k T_k)``
(:func:`handmodel.estimation.relaxed.surface_columns`), plus Gaussian noise of
``noise_std`` [N m] if asked.

This is a test of the estimators on their own model (contacts off the candidate
positions and ratios, more phalanges touching than the torques determine), not a
simulation of contact mechanics: for that see :mod:`handmodel.sim.mujoco.free_object`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError, SolverError

__all__ = ["BalancedGrasp", "balanced_contacts"]


@dataclass(frozen=True)
class BalancedGrasp:
    """One synthetic grasp (one sample, ``m`` phalanges over every finger).

    Attributes:
        problems: ``{finger: EstimationProblem}`` whose ``tau`` the contacts cause.
        normal: (m,) true normal forces [N] (0: not touching), fingers in order.
        tangential: (m,) true tangential forces [N].
        u: (m,) true positions on the palmar segments (NaN: not touching).
        mass: The object's mass [kg].
        center: (3,) its centre of mass, base frame [m].
        gravity: (3,) gravity, base frame [m/s^2].
        balance: (3,) ``sum F + m g`` [N]: zero to round-off.
    """

    problems: Mapping
    normal: np.ndarray
    tangential: np.ndarray
    u: np.ndarray
    mass: float
    center: np.ndarray
    gravity: np.ndarray
    balance: np.ndarray


def balanced_contacts(
    estimators: Mapping,
    q: Mapping,
    gravity,
    mass: float,
    rng: np.random.Generator,
    *,
    touch: float = 0.6,
    mu: float = 0.5,
    force_range: tuple[float, float] = (0.5, 3.0),
    min_force: float = 0.1,
    noise_std: float = 0.0,
    plane_normal=None,
    center_offset: float = 0.0,
    grid=None,
    tries: int = 200,
) -> BalancedGrasp:
    """Draw one balanced grasp (module docstring).

    Args:
        estimators: ``{finger: ContactEstimator}``, base frames the palm.
        q: ``{finger: (n,) coordinates}`` [rad].
        gravity: (3,) [m/s^2], base frame.
        mass: The object's mass [kg], > 0.
        rng: The random generator.
        touch: Probability that each phalanx touches (at least one per finger).
        mu: Bound of the tangential-to-normal ratios.
        force_range: Range of the drawn normal forces before the correction [N].
        min_force: Least normal force of a touching phalanx after it [N].
        noise_std: Torque noise standard deviation [N m].
        plane_normal: The grasp plane's normal (a planar grasp: 3 balance equations,
            the centre in the contacts' plane), or ``None`` (6 equations).
        center_offset: Standard deviation of the centre of mass from the touching
            contacts' centroid [m] (0: at the centroid).
        grid: A :class:`~handmodel.estimation.prior.ContactPrior`: draw each position
            and ratio among its candidates, by their probabilities (``None``: ``u ~ U[0.1, 0.9]``,
            ``gamma ~ U[-mu, mu]``).
        tries: Draws before giving up.

    Raises:
        ParameterError: Bad mass or options.
        SolverError: No draw balanced the object in ``tries``.
    """
    from ..estimation.held_object import object_rows
    from ..estimation.methods._relaxed import columns

    if not (np.isfinite(mass) and mass > 0):
        raise ParameterError(f"mass must be a finite number > 0 [kg], got {mass!r}")
    if not (0 < touch <= 1 and mu >= 0 and min_force >= 0 and noise_std >= 0):
        raise ParameterError("touch must be in (0, 1], mu, min_force, noise_std >= 0")
    g = np.asarray(gravity, float)
    problems = {k: e.build(np.asarray(q[k], float), 1.0, g) for k, e in estimators.items()}
    cols = {k: columns(problems[k], e) for k, e in estimators.items()}
    names = list(estimators)
    nrm = None if plane_normal is None else np.asarray(plane_normal, float)
    if nrm is not None:
        nrm = nrm / np.linalg.norm(nrm)
    for _ in range(int(tries)):
        touching: list[np.ndarray] = []
        u: list[np.ndarray] = []
        gam: list[np.ndarray] = []
        for k in names:
            m = cols[k].Na.shape[2]
            t = np.asarray(rng.random(m) < touch)
            if not t.any():
                t[rng.integers(m)] = True
            touching.append(t)
            if grid is None:
                u.append(np.asarray(rng.uniform(0.1, 0.9, m)))
                gam.append(np.asarray(rng.uniform(-mu, mu, m)))
            else:  # the grid's candidates: the estimators' hypotheses hold
                u.append(_pick(grid.locations, grid.location_weights, rng))
                gam.append(_pick(grid.ratios, grid.ratio_weights, rng))
        t_all, u_all, g_all = np.concatenate(touching), np.concatenate(u), np.concatenate(gam)
        d = np.concatenate(
            [cols[k].normals[0] + gk[:, None] * cols[k].tangents[0] for k, gk in zip(names, gam)]
        )
        p = np.concatenate(
            [cols[k].a[0] + uk[:, None] * (cols[k].b[0] - cols[k].a[0]) for k, uk in zip(names, u)]
        )
        center = p[t_all].mean(axis=0) + rng.normal(0.0, center_offset, 3)
        if nrm is not None:  # in the plane of the contacts
            center = center - ((center - p[t_all].mean(axis=0)) @ nrm) * nrm
        B, b, _ = object_rows(
            p[None, t_all], d[None, t_all], center[None], mass * g[None], nrm, moments=True
        )
        B, b = B[0], b[0]
        n0 = rng.uniform(force_range[0], force_range[1], int(t_all.sum()))
        corr, *_ = np.linalg.lstsq(B, b - B @ n0, rcond=None)
        n_t = n0 + corr
        if np.linalg.norm(B @ n_t - b) > 1e-9 * max(1.0, float(np.linalg.norm(b))):
            continue  # these directions cannot hold the object
        if n_t.min() < min_force:
            continue
        normal = np.zeros(len(t_all))
        normal[t_all] = n_t
        F = normal[:, None] * d
        break
    else:
        raise SolverError(
            f"no balanced grasp in {tries} draws: the contact directions cannot hold a "
            f"{mass} kg object against gravity {g.tolist()} here; change the postures, the "
            "mass or touch"
        )
    tau_all, j = {}, 0
    for k in names:
        c, m = cols[k], cols[k].Na.shape[2]
        nk, uk, gk = normal[j : j + m], u_all[j : j + m], g_all[j : j + m]
        A = (1 - uk) * c.Na[0] + uk * c.Nb[0] + gk * c.T[0]  # (n, m)
        tau = A @ nk + (rng.normal(0.0, noise_std, A.shape[0]) if noise_std else 0.0)
        tau_all[k] = dataclasses.replace(problems[k], tau=tau[None, :])
        j += m
    u_out = np.where(normal > 0, u_all, np.nan)
    return BalancedGrasp(
        problems=tau_all,
        normal=normal,
        tangential=g_all * normal,
        u=u_out,
        mass=float(mass),
        center=center,
        gravity=g,
        balance=F.sum(axis=0) + mass * g,
    )


def _pick(values: np.ndarray, weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One of each row's ``values`` (m, L), drawn by the row's ``weights``."""
    cum = np.cumsum(weights, axis=1)
    idx = (rng.random((len(values), 1)) * cum[:, -1:] > cum).sum(axis=1)
    return values[np.arange(len(values)), np.minimum(idx, values.shape[1] - 1)]
