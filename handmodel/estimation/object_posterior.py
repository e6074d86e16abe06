"""Several fingers on one free object: the joint posterior over every finger's contacts.

Each finger alone, the ``"auto"`` estimator (:mod:`handmodel.estimation.posterior`)
weighs its contact explanations ``h_f`` (which phalanges touch, where on the palmar
segment, how inclined) by ``p(tau_f | h_f) p(h_f)``. When the fingers hold one free
object at rest, its balance adds equations over all of them (the library's sign: the
forces the phalanges exert on the object; base frame the palm, see
:mod:`handmodel.estimation.object_balance`)::

    b = B_h n + e_obj,   B_h n = [sum_k n_k d_k ; sum_k (p_k - c) x n_k d_k],
    b = [-m g ; 0],      e_obj ~ N(0, diag(sigma_obj^2))

with, under a joint explanation ``h = (h_1, ..., h_F)``, the force direction
``d_k = normal_k + gamma_k tangent_k`` and point ``p_k`` of each touching phalanx
fixed (its ``u_k`` and ``gamma_k``), so the rows are linear in the normal forces ``n``.

**The posterior.** ``p(h | tau, b) ∝ prod_f p(h_f) p(tau_f | h_f) p(b | tau, h)``:
given ``h`` the fingers' forces have the Gaussian posteriors ``N(m_h, P_h)``
(untruncated; independent across fingers) of the per-finger model, the balance is a
linear-Gaussian observation of them, and

* ``p(b | tau, h) = N(b; B m_h, B P_h B^T + Sigma_obj)`` times the ratio of the
  orthant probabilities ``P(n >= 0)`` after and before it (exact for the Gaussian
  part; the orthant probability after the update is taken as the product of the
  fingers' own, which neglects the correlation the balance puts between fingers);
* the forces given ``h`` are ``N(m', P')`` (the Kalman update of ``N(m_h, P_h)`` by
  the balance rows) restricted to ``n >= 0``, drawn as in the per-finger posterior.

Per finger the ``candidates`` most probable explanations of its own posterior are
kept (``candidate_mass`` says how much of it they hold); the joint explanations are
their products, at most ``max_explanations`` (fewer candidates per finger for more
fingers).

**Noise.** Torques: each finger's :class:`~handmodel.estimation.posterior.TorqueNoise`
(by default its prior's). Balance rows: ``Sigma_obj`` is diagonal with the force rows'
deviation ``sqrt((mass_sigma |g|)^2 + balance_std[0]^2)`` [N] and the moment rows'
``sqrt((center_sigma m |g|)^2 + balance_std[1]^2)`` [N m] (``HeldObject`` sigmas: the
object's mass and pose uncertainty; ``balance_std``: what nothing else accounts for),
plus the candidates' own error: the true ratio and position of a contact lie between
the candidates, so each force's direction is off by about ``ratio_std`` tangential
newtons per newton and its point by ``location_std`` of its segment, which adds
``sum_k m_k^2 (ratio_std^2 t_k t_k^T + location_std^2 s_k s_k^T)`` to the rows'
covariance (``t_k``, ``s_k``: the rows of a unit tangential force and of the moment of
moving the point along the segment; ``m_k`` the finger's own mean force under ``h``,
a plug-in value).

**Checks.** ``balance_residual``: the posterior mean of ``B n - b`` [N], [N m];
``balance_chi2``: ``v^T S^-1 v`` of the most probable explanation (``r`` degrees of
freedom), ``consistent`` when below the 0.999 quantile of the chi-squared law: a wrong
mass or pose, or no candidate that can hold the object, show there.
``balance=False`` gives the fingers' own posteriors (over the same candidates) with
the same checks: the estimate without the object's equations.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError, ParameterError, UnknownNameError
from ._object_unknowns import finger_coordinates, split_columns
from .estimator import ContactEstimator, gravity_input
from .held_object import HeldObject
from .problem import EstimationProblem
from .relaxed import SurfaceColumns

__all__ = ["ObjectPosteriorEstimate", "ObjectPosteriorEstimator", "ObjectPosteriorProblem"]


@dataclass(frozen=True)
class ObjectPosteriorProblem:
    """What :meth:`ObjectPosteriorEstimator.build` returns (N samples, m phalanges).

    Attributes:
        fingers: ``{finger: EstimationProblem}`` (torques ``tau_f`` [N m]).
        surfaces: ``{finger: SurfaceColumns}`` at the samples' postures.
        columns: ``(finger, phalanx link)`` of each force, fingers in order.
        center: (N, 3) the object's centre of mass [m], base frame.
        weight: (N, 3) its weight ``m g`` [N].
        sigma: (N, r) deviation of each balance row ([N] forces, [N m] moments).
        rows: Label of each balance row.
        single: One sample was given.
    """

    fingers: Mapping[str, EstimationProblem]
    surfaces: Mapping[str, SurfaceColumns]
    columns: tuple[tuple[str, str], ...]
    center: np.ndarray
    weight: np.ndarray
    sigma: np.ndarray
    rows: tuple[str, ...]
    single: bool = False


@dataclass(frozen=True)
class ObjectPosteriorEstimate:
    """What :meth:`ObjectPosteriorEstimator.solve` returns.

    Attributes:
        columns: ``(finger, phalanx link)`` of each force.
        forces: (N, m) posterior mean normal force on the object [N].
        tangential: (N, m) posterior mean tangential force, along each segment toward
            the tip [N].
        location: (N, m) force-weighted mean position ``u`` on the palmar segment.
        probability: (N, m) posterior probability that each phalanx touches.
        interval: (N, m, 2) central credible interval of each normal force [N].
        level: Its probability.
        balance_residual: (N, r) posterior mean of ``B n - b``: forces [N], moments
            [N m] (:attr:`balance_rows`).
        balance_rows: Their labels.
        balance_chi2: (N,) ``v^T S^-1 v`` of the most probable joint explanation.
        consistent: (N,) ``balance_chi2`` below the 0.999 quantile of chi-squared.
        candidate_mass: (N,) product of the fingers' posterior mass in their candidates.
        log_evidence: (N,) log marginal likelihood of the torques (and the balance).
        explanations: (N,) number of joint explanations weighed.
        balance: The balance was used (``False``: only measured).
    """

    columns: tuple[tuple[str, str], ...]
    forces: np.ndarray
    tangential: np.ndarray
    location: np.ndarray
    probability: np.ndarray
    interval: np.ndarray
    level: float
    balance_residual: np.ndarray
    balance_rows: tuple[str, ...]
    balance_chi2: np.ndarray
    consistent: np.ndarray
    candidate_mass: np.ndarray
    log_evidence: np.ndarray
    explanations: np.ndarray
    balance: bool

    def per_finger(self, values=None) -> dict[str, np.ndarray]:
        """``{finger: values[..., its columns]}`` (default: the forces)."""
        return split_columns(self.columns, self.forces if values is None else values)


def _positive(name: str, v) -> float:
    if (
        isinstance(v, bool)
        or not isinstance(v, (int, float, np.number))
        or not (np.isfinite(v) and v > 0)
    ):
        raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


def _count(name: str, v, low: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
        raise ParameterError(f"{name} must be an integer >= {low}, got {v!r}")
    return int(v)


class ObjectPosteriorEstimator:
    """The fingers' contact posteriors joined by the held object's balance.

    Args:
        fingers: A :class:`~handmodel.HandEstimator` or ``{finger: ContactEstimator}``
            (any method: they give the torques and the palmar surfaces); every
            finger's base frame must be the hand's (the palm).
        held: The :class:`~handmodel.estimation.held_object.HeldObject`.
        plane_normal: Unit normal of the grasp plane (3 balance rows), or ``None``
            (6).
        moments: Include the moment rows (they need the object's centre).
        priors: ``{finger: ContactPrior}`` (default: each finger's ``"auto"`` prior,
            :func:`handmodel.estimation.methods.auto.prior_for`).
        noise: ``{finger: TorqueNoise}`` (default: each prior's).
        balance_std: ``(force [N], moment [N m])`` error of the balance rows that no
            contact accounts for (> 0).
        ratio_std: Error of the candidates' tangential ratios [-] (>= 0): the true
            ratio between two candidates.
        location_std: Error of the candidates' positions on the segment [-] (>= 0).
        candidates: Explanations kept per finger (>= 1).
        max_explanations: Bound on the joint explanations (their product).
        balance: Use the balance (``False``: measure it only).
        level: Probability of the credible intervals, in (0, 1).
        draws: Posterior draws per sample (>= 10).
        seed: Seed of the draws (with each sample's torques).

    Raises:
        ParameterError: Bad fingers, object, priors or options.
    """

    def __init__(
        self,
        fingers,
        held: HeldObject,
        *,
        plane_normal: Sequence[float] | None = (0.0, 1.0, 0.0),
        moments: bool = True,
        priors: Mapping | None = None,
        noise: Mapping | None = None,
        balance_std: tuple[float, float] = (0.05, 0.005),
        ratio_std: float = 0.2,
        location_std: float = 0.1,
        candidates: int = 32,
        max_explanations: int = 4096,
        balance: bool = True,
        level: float = 0.9,
        draws: int = 200,
        seed: int = 0,
    ) -> None:
        from .methods.auto import prior_for
        from .object_balance import ObjectBalanceEstimator
        from .posterior import TorqueNoise

        # the fingers, the object and the plane as the least-squares estimator checks them
        base = ObjectBalanceEstimator(fingers, held, plane_normal=plane_normal, moments=moments)
        self.hand = base.hand
        self.estimators: dict[str, ContactEstimator] = base.estimators
        self.held, self.plane_normal, self.moments = held, base.plane_normal, base.moments
        self.columns = base.columns
        priors, noise = dict(priors or {}), dict(noise or {})
        for name, given in (("priors", priors), ("noise", noise)):
            for k in given:
                if k not in self.estimators:
                    raise UnknownNameError("finger", k, self.estimators, f"in {name}")
        self.priors = {k: prior_for(e.finger, priors.get(k)) for k, e in self.estimators.items()}
        self.noise = {}
        for k, p in self.priors.items():
            n = noise.get(k) or TorqueNoise(p.noise_std, p.noise_scales, p.noise_weights)
            if not isinstance(n, TorqueNoise):
                raise ParameterError(f"noise[{k!r}] must be a TorqueNoise, got {n!r}")
            self.noise[k] = n
            if p.phalanges != self.estimators[k].finger.m:
                raise ParameterError(
                    f"finger {k!r}: the prior is for {p.phalanges} phalanges, the finger has "
                    f"{self.estimators[k].finger.m}"
                )
        bs = tuple(balance_std)
        if len(bs) != 2:
            raise ParameterError(f"balance_std must be (force [N], moment [N m]), got {bs!r}")
        self.balance_std = (_positive("balance_std[0]", bs[0]), _positive("balance_std[1]", bs[1]))
        for name, v in (("ratio_std", ratio_std), ("location_std", location_std)):
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not (np.isfinite(v) and v >= 0)
            ):
                raise ParameterError(f"{name} must be a finite number >= 0, got {v!r}")
        self.ratio_std, self.location_std = float(ratio_std), float(location_std)
        self.candidates = _count("candidates", candidates, 1)
        self.max_explanations = _count("max_explanations", max_explanations, 1)
        self.balance = bool(balance)
        if not (isinstance(level, (int, float)) and 0 < level < 1):
            raise ParameterError(f"level must be a probability in (0, 1), got {level!r}")
        self.level = float(level)
        self.draws = _count("draws", draws, 10)
        self.seed = _count("seed", seed, 0)
        for e in self.estimators.values():
            _ = e.surfaces  # bad geometry fails now

    # ------------------------------------------------------------------ build
    def build(self, q, f, g=None) -> ObjectPosteriorProblem:
        """Every finger's torques and surface columns, and the object's balance rows.

        Args:
            q: ``{finger: q_f}`` [rad], or with a HandEstimator the hand's vector.
            f: Tendon force [N], scalar or (N,).
            g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None``: none.

        Raises:
            UnknownNameError: ``q`` misses a finger or names an unknown one.
            InputError: Bad shapes or values.
        """
        from .methods._relaxed import columns

        qs = finger_coordinates(self.estimators, self.hand, q)
        problems = {k: e.build(qs[k], f, g) for k, e in self.estimators.items()}
        N = next(iter(problems.values())).size
        if any(p.size != N for p in problems.values()):
            raise InputError("every finger needs the same number of samples", "q")
        surfaces = {k: columns(problems[k], e) for k, e in self.estimators.items()}
        gs = gravity_input(g, N)
        g_arr = np.zeros((N, 3)) if gs is None else np.broadcast_to(gs, (N, 3))
        h = self.held
        gnorm = np.linalg.norm(g_arr, axis=1)
        s_f = np.hypot(h.mass_sigma * gnorm, self.balance_std[0])
        s_m = np.hypot(h.center_sigma * h.mass * gnorm, self.balance_std[1])
        rows: tuple[str, ...]
        if self.plane_normal is None:
            rows = ("force x", "force y", "force z", "moment x", "moment y", "moment z")
            n_f = 3
        else:
            rows, n_f = ("force e1", "force e2", "moment n"), 2
        if not self.moments:
            rows = rows[:n_f]
        sigma = np.concatenate(
            [np.repeat(s_f[:, None], n_f, 1), np.repeat(s_m[:, None], len(rows) - n_f, 1)], 1
        )
        return ObjectPosteriorProblem(
            fingers=problems,
            surfaces=surfaces,
            columns=self.columns,
            center=np.array(h.centers(N)),
            weight=h.mass * g_arr,
            sigma=sigma,
            rows=tuple(f"object:{r}" for r in rows),
            single=all(p.single for p in problems.values()),
        )

    # ------------------------------------------------------------------ solve
    def solve(self, problem: ObjectPosteriorProblem) -> ObjectPosteriorEstimate:
        """The joint posterior of every sample (module docstring)."""
        from scipy.stats import chi2 as chi2_law

        from ._object_joint import candidates, joint_posterior

        names = list(self.estimators)
        F = len(names)
        K = max(1, min(self.candidates, int(np.floor(self.max_explanations ** (1 / F) + 1e-9))))
        N = len(problem.center)
        outs = []
        for i in range(N):
            cands = [
                candidates(
                    problem.surfaces[k],
                    i,
                    problem.fingers[k].tau,
                    self.priors[k],
                    self.noise[k],
                    K,
                )
                for k in names
            ]
            key = np.concatenate([problem.fingers[k].tau[i] for k in names])
            outs.append(
                joint_posterior(
                    cands,
                    problem.center[i],
                    problem.weight[i],
                    problem.sigma[i],
                    self.plane_normal,
                    self.moments,
                    ratio_std=self.ratio_std,
                    location_std=self.location_std,
                    balance=self.balance,
                    level=self.level,
                    draws=self.draws,
                    seed=self.seed,
                    key=key,
                )
            )
        chi2 = np.array([o.chi2 for o in outs])
        result = ObjectPosteriorEstimate(
            columns=self.columns,
            forces=np.array([o.forces for o in outs]),
            tangential=np.array([o.tangential for o in outs]),
            location=np.array([o.location for o in outs]),
            probability=np.array([o.probability for o in outs]),
            interval=np.array([o.interval for o in outs]),
            level=self.level,
            balance_residual=np.array([o.residual for o in outs]),
            balance_rows=problem.rows,
            balance_chi2=chi2,
            consistent=chi2 <= chi2_law.ppf(0.999, len(problem.rows)),
            candidate_mass=np.array([o.mass for o in outs]),
            log_evidence=np.array([o.log_evidence for o in outs]),
            explanations=np.array([o.explanations for o in outs]),
            balance=self.balance,
        )
        if problem.single:
            from .._validation import unbatch

            return unbatch(result, keep=("columns", "balance_rows", "level", "balance"))
        return result

    def estimate(self, q, f, g=None) -> ObjectPosteriorEstimate:
        """Build and solve (see :meth:`build`, :meth:`solve`)."""
        return self.solve(self.build(q, f, g))

    def contact_center(
        self, problem: ObjectPosteriorProblem, estimate: ObjectPosteriorEstimate
    ) -> np.ndarray:
        """(N, 3) the object's centre from an estimate's contacts [m], base frame: the
        point nearest the palmar normals at the phalanges likely touching (probability
        > 0.5, at their mean position ``location``), exact for a round object
        (:func:`~handmodel.estimation.held_object.center_from_contacts`); e.g. from the
        fingers alone (``balance=False``), for a :class:`HeldObject` whose pose is not
        known (give it a ``center_sigma``).

        Raises:
            ParameterError: A sample whose likely contacts do not locate a centre.
        """
        from .held_object import center_from_contacts

        prob = np.atleast_2d(estimate.probability)
        loc = np.atleast_2d(estimate.location)
        out = np.empty((len(prob), 3))
        for i in range(len(prob)):
            pts, nrm, j = [], [], 0
            for k in self.estimators:
                c = problem.surfaces[k]
                for jj in range(c.Na.shape[2]):
                    if prob[i, j] > 0.5 and np.isfinite(loc[i, j]):
                        pts.append(c.a[i, jj] + loc[i, j] * (c.b[i, jj] - c.a[i, jj]))
                        nrm.append(c.normals[i, jj])
                    j += 1
            if len(pts) < 2:
                raise ParameterError(
                    f"sample {i}: fewer than two likely contacts; they do not locate the "
                    "object's centre"
                )
            out[i] = center_from_contacts(np.array(pts), np.array(nrm), self.plane_normal)
        return out
