"""Several fingers on one free object: the object's balance as added equations.

Per finger, the contact forces explain the joint torques, ``A_f lambda_f = tau_f``
(:class:`~handmodel.estimation.problem.EstimationProblem`). When the fingers hold one
free object at rest, the object is in balance too, and that adds equations the
per-finger estimate ignores. With every finger's base frame the palm (the hand's base
frame), gravity ``g`` [m/s^2] and the object's mass ``m`` [kg] and centre of mass ``c``
[m] in that frame::

    sum_k lambda_k d_k + m g = 0                       (forces on the object [N])
    sum_k (p_k - c) x (lambda_k d_k) = 0               (moments about c [N m])

Sign convention (the library's): ``lambda_k >= 0`` is the normal force phalanx ``k``
exerts on the object along its contact direction ``d_k`` (base frame), at its contact
point ``p_k``; the object receives ``+lambda_k d_k`` and each phalanx receives its
opposite, ``-lambda_k d_k``. Planar grasps (``plane_normal`` given: the normal of the
flexion plane, the rig's ``+y``) keep the two in-plane force components and the moment
about the plane normal (3 equations); ``plane_normal=None`` keeps all 6.

The stacked system over every phalanx of every finger, fingers in order,
``M lambda = b`` with ``M = [blockdiag(A_f); B]``, ``b = [tau_f; b_obj]``, is built by
:meth:`ObjectBalanceEstimator.build` (an :class:`ObjectBalanceProblem`, inspectable)
and solved by :meth:`ObjectBalanceEstimator.solve` as non-negative weighted least
squares: each row divided by its standard deviation,

* torque rows by ``torque_sigma`` [N m] (the torques' noise);
* object force rows by ``mass_sigma |g|`` [N] (the weight's uncertainty);
* object moment rows by ``center_sigma m |g|`` [N m] (a centre off by ``dc`` leaves a
  moment ``dc x m g``).

A standard deviation of zero (known mass, known pose) makes those rows equality
constraints, imposed by weighting (Lawson and Hanson, *Solving Least Squares Problems*,
ch. 22): their deviation is floored at ``equality_ratio`` times the torque rows', so
they hold to about that relative accuracy when the other rows cannot all be met.

Two contact models:

* ``friction=None`` (default): those of the per-finger problems (by default the paper's
  H1*, H2*: one normal force per phalanx at its midpoint), one unknown per phalanx.
  Where the true contacts are elsewhere or carry friction, the object's equations cannot
  all hold with them: ``ObjectBalanceEstimate.object_residual`` says by how much and
  ``consistent`` flags it.
* ``friction=mu`` (planar grasps): each phalanx's force anywhere in its friction cone
  at the paper's contact point on its palmar surface
  (:attr:`ContactEstimator.surfaces <handmodel.ContactEstimator.surfaces>`, the
  relaxed estimators' ``"friction"`` level): in the plane the cone is the conic hull of
  its two edges ``n +- mu t``, so two non-negative unknowns per phalanx, normal force
  ``c+ + c-``, tangential ``mu (c+ - c-)`` (along the surface tangent ``t``, toward
  the phalanx's distal end). That doubles the unknowns: the tangential forces get a
  zero-mean prior of deviation ``tangential_sigma`` [N] (rows ``tangential / sigma =
  0``, labelled ``"prior:..."``) that picks, among the forces the torques and the
  object allow, the ones with the least friction; ``determined`` is then judged on the
  torque and object rows alone (usually not: the estimate leans on the prior).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _linalg
from .._validation import as_real
from ..exceptions import InputError, ParameterError, SolverError, UnknownNameError
from ._object_unknowns import finger_coordinates, finger_unknowns, split_columns
from .estimator import ContactEstimator, gravity_input
from .held_object import HeldObject, object_rows
from .problem import EstimationProblem

__all__ = [
    "HeldObject",
    "ObjectBalanceEstimate",
    "ObjectBalanceEstimator",
    "ObjectBalanceProblem",
    "object_rows",
]


# ---------------------------------------------------------------------- problem
@dataclass(frozen=True)
class ObjectBalanceProblem:
    """The stacked system, before solving (``N`` samples, ``m`` forces, ``R`` rows).

    Attributes:
        fingers: ``{finger: EstimationProblem}`` the torque rows come from.
        columns: ``(finger, phalanx link)`` of each force, fingers in order.
        M: (N, R, p) stacked matrix over the ``p`` unknowns (``m`` normal forces, or
            ``2 m`` cone edges with ``friction``): every finger's contact map ``A_f``
            [m] on its own rows and columns, then the object's rows
            (:func:`~handmodel.estimation.held_object.object_rows`), then the prior's.
        b: (N, R) right-hand side: the torques ``tau_f`` [N m], then the object's.
        sigma: (N, R) standard deviation of each row (its unit), floored for equalities.
        rows: Label of each row (``"finger:coordinate"``, ``"object:force e1"``, ...).
        n_torque: The number of torque rows (the object's follow).
        n_object: The number of object rows (any prior rows follow).
        normal_map: (m, p) normal force of each phalanx from the ``p`` unknowns.
        tangential_map: (m, p) tangential force of each phalanx from the unknowns.
        center: (N, 3) the object's centre of mass [m].
        weight: (N, 3) its weight ``m g`` [N].
        plane_normal: The grasp plane's normal, or ``None``.
        single: One sample was given.
    """

    fingers: Mapping[str, EstimationProblem]
    columns: tuple[tuple[str, str], ...]
    M: np.ndarray
    b: np.ndarray
    sigma: np.ndarray
    rows: tuple[str, ...]
    n_torque: int
    n_object: int
    normal_map: np.ndarray
    tangential_map: np.ndarray
    center: np.ndarray
    weight: np.ndarray
    plane_normal: np.ndarray | None
    single: bool = False

    @property
    def weighted(self) -> tuple[np.ndarray, np.ndarray]:
        """``(M / sigma, b / sigma)``: the dimensionless system the solver minimises."""
        return self.M / self.sigma[:, :, None], self.b / self.sigma


@dataclass(frozen=True)
class ObjectBalanceEstimate:
    """What :meth:`ObjectBalanceEstimator.solve` returns.

    Attributes:
        columns: ``(finger, phalanx link)`` of each force.
        forces: (N, m) normal forces on the object, >= 0 [N], fingers in order.
        tangential: (N, m) tangential forces along each surface tangent [N] (zeros
            without ``friction``).
        torque_residual: (N, n_total) ``A_f lambda_f - tau_f`` of every finger [N m].
        object_residual: (N, r) ``B lambda - b``: what the forces leave of the object's
            balance, forces [N] then moments [N m] (:attr:`object_rows`).
        object_rows: Label of each object row.
        consistent: (N,) the object's equations agree with the torques: the torque
            rows' residual within ``fit_tol |tau| + 3 torque_sigma sqrt(n_total)``, the
            object's force rows within ``fit_tol`` of the grasp's force scale
            (``max(sum lambda, m |g|)``) plus three ``mass_sigma |g|``, its moment rows
            within that scale times the largest contact distance from the centre plus
            three ``center_sigma m |g|``. A wrong mass or pose, or contacts the model
            misplaces, show here.
        rank: (N,) rank of the torque and object rows (``p``: every unknown
            determined).
        condition: (N,) condition number of the stacked system with each row scaled to
            unit norm.
        ill_conditioned: (N,) rank below ``p`` or condition above ``max_condition``.
        determined: (N,) rank equals ``p``.
        valid: (N,) determined, well conditioned, consistent, finite, in joint limits.
    """

    columns: tuple[tuple[str, str], ...]
    forces: np.ndarray
    tangential: np.ndarray
    torque_residual: np.ndarray
    object_residual: np.ndarray
    object_rows: tuple[str, ...]
    consistent: np.ndarray
    rank: np.ndarray
    condition: np.ndarray
    ill_conditioned: np.ndarray
    determined: np.ndarray
    valid: np.ndarray

    def per_finger(self, values=None) -> dict[str, np.ndarray]:
        """``{finger: values[..., its columns]}`` (default: the forces)."""
        return split_columns(self.columns, self.forces if values is None else values)


# ---------------------------------------------------------------------- estimator
class ObjectBalanceEstimator:
    """Every finger's torque balance and the held object's balance, solved together.

    Args:
        fingers: A :class:`~handmodel.HandEstimator` (its per-finger estimators) or
            ``{finger: ContactEstimator}``; every finger's base frame must be the hand's
            (the palm), where the object's centre and gravity are given.
        held: The :class:`HeldObject`.
        plane_normal: Unit normal of the grasp (flexion) plane in the base frame, or
            ``None`` for the 6 spatial equations.
        moments: Include the moment equations (they need the contact points: the
            model's, by default the phalanges' midpoints).
        torque_sigma: Standard deviation of the joint torques [N m], > 0.
        equality_ratio: Floor of an object row's deviation relative to the torque rows'
            (``torque_sigma``, divided by the largest contact-map entry [m] for forces),
            for the rows known exactly.
        fit_tol: Relative tolerance of ``consistent``.
        max_condition: Stacked systems above this condition number are flagged.
        friction: ``None`` (normal forces only) or the friction coefficient ``mu`` > 0
            of the cone model (planar grasps only; see the module's docstring).
        tangential_sigma: Prior deviation of each tangential force [N] with
            ``friction``.

    Raises:
        ParameterError: No fingers, a finger that is not a ContactEstimator, a bad
            plane normal, or a tolerance that is not a finite positive number.
    """

    def __init__(
        self,
        fingers,
        held: HeldObject,
        *,
        plane_normal: Sequence[float] | None = (0.0, 1.0, 0.0),
        moments: bool = True,
        torque_sigma: float = 1e-3,
        equality_ratio: float = 1e-6,
        fit_tol: float = 1e-6,
        max_condition: float = 1e8,
        friction: float | None = None,
        tangential_sigma: float = 1.0,
    ) -> None:
        from .hand import HandEstimator

        self.hand = fingers.hand if isinstance(fingers, HandEstimator) else None
        ests = fingers.estimators if isinstance(fingers, HandEstimator) else fingers
        if not isinstance(ests, Mapping) or not ests:
            raise ParameterError(
                "fingers must be a HandEstimator or a non-empty {finger: ContactEstimator}"
            )
        for k, e in ests.items():
            if not isinstance(e, ContactEstimator):
                raise ParameterError(
                    f"finger {k!r}: expected a ContactEstimator, got {type(e).__name__}"
                )
        if not isinstance(held, HeldObject):
            raise ParameterError(f"held must be a HeldObject, got {type(held).__name__}")
        for name, v in (
            ("torque_sigma", torque_sigma),
            ("equality_ratio", equality_ratio),
            ("fit_tol", fit_tol),
        ):
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")
        if not max_condition > 1:
            raise ParameterError(f"max_condition must be > 1, got {max_condition!r}")
        if friction is not None:
            if not (np.isfinite(friction) and friction > 0):
                raise ParameterError(
                    f"friction must be None or a finite coefficient > 0, got {friction!r}"
                )
            if plane_normal is None:
                raise ParameterError(
                    "friction needs a planar grasp (plane_normal): the cone is the conic "
                    "hull of its two edges only in the plane"
                )
        if not (np.isfinite(tangential_sigma) and tangential_sigma > 0):
            raise ParameterError(
                f"tangential_sigma must be a finite number > 0 [N], got {tangential_sigma!r}"
            )
        if plane_normal is not None:
            n = as_real(plane_normal, "plane_normal")
            if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
                raise ParameterError(
                    f"plane_normal must be a nonzero 3-vector (the grasp plane's normal, "
                    f"base frame) or None, got {plane_normal!r}"
                )
        self.plane_normal: np.ndarray | None = (
            None if plane_normal is None else n / np.linalg.norm(n)
        )
        self.estimators: dict[str, ContactEstimator] = dict(ests)
        self.held = held
        self.moments = bool(moments)
        self.torque_sigma = float(torque_sigma)
        self.equality_ratio = float(equality_ratio)
        self.fit_tol = float(fit_tol)
        self.max_condition = float(max_condition)
        self.friction = None if friction is None else float(friction)
        self.tangential_sigma = float(tangential_sigma)
        if self.friction is not None:
            for e in self.estimators.values():
                _ = e.surfaces  # bad geometry fails now
        self.columns = tuple(
            (k, p) for k, e in self.estimators.items() for p in e.finger.phalanges
        )

    # ------------------------------------------------------------------ build
    def build(self, q, f, g=None) -> ObjectBalanceProblem:
        """Build every finger's problem and stack them with the object's rows.

        Args:
            q: ``{finger: q_f}`` [rad] (every finger), or with a HandEstimator the
                hand's vector (n,) or (N, n).
            f: Tendon force [N], scalar or (N,), one for every finger.
            g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None``: none (the
                object weightless).

        Raises:
            UnknownNameError: ``q`` names a finger the estimator does not have, or
                misses one.
            InputError: Bad shapes or values.
        """
        qs = finger_coordinates(self.estimators, self.hand, q)
        problems = {k: e.build(qs[k], f, g) for k, e in self.estimators.items()}
        return self.assemble(problems, g)

    def assemble(self, problems: Mapping[str, EstimationProblem], g=None) -> ObjectBalanceProblem:
        """Stack built per-finger problems (e.g. from ``ContactEstimator.build``, or
        edited ones) with the object's rows.

        Raises:
            UnknownNameError: A finger missing or unknown.
            InputError: Problems with different sample counts, or bad gravity.
        """
        for k in problems:
            if k not in self.estimators:
                raise UnknownNameError("finger", k, self.estimators, "in problems")
        for k in self.estimators:
            if k not in problems:
                raise UnknownNameError("finger", k, problems, "problems needs every finger")
        ps = [problems[k] for k in self.estimators]
        N = ps[0].size
        if any(p.size != N for p in ps):
            raise InputError(
                "the fingers' problems have different sample counts "
                f"{[p.size for p in ps]}; give every finger the same samples",
                "problems",
            )
        blocks = [
            finger_unknowns(self.estimators[k], p, self.friction)
            for k, p in zip(self.estimators, ps)
        ]
        m = sum(p.A.shape[2] for p in ps)
        n_p = sum(blk[0].shape[2] for blk in blocks)
        n_t = sum(p.A.shape[1] for p in ps)
        gs = gravity_input(g, N)
        g_arr = np.zeros((N, 3)) if gs is None else np.broadcast_to(gs, (N, 3))
        weight = self.held.mass * g_arr
        center = self.held.centers(N)
        points = np.concatenate([blk[2] for blk in blocks], axis=1)
        vecs = np.concatenate([blk[1] for blk in blocks], axis=1)
        B, b_obj, obj_names = object_rows(
            points, vecs, center, weight, self.plane_normal, self.moments
        )
        Wn, Wt = np.zeros((m, n_p)), np.zeros((m, n_p))
        labels: list[str] = []
        torque = np.zeros((N, n_t, n_p))
        tau = np.zeros((N, n_t))
        r0 = c0 = j0 = 0
        for k, p, (cols, _, _, wn, wt) in zip(self.estimators, ps, blocks):
            n_f, m_f, p_f = p.A.shape[1], p.A.shape[2], cols.shape[2]
            torque[:, r0 : r0 + n_f, c0 : c0 + p_f] = cols
            tau[:, r0 : r0 + n_f] = p.tau
            Wn[j0 : j0 + m_f, c0 : c0 + p_f] = wn
            Wt[j0 : j0 + m_f, c0 : c0 + p_f] = wt
            names = self.estimators[k].finger.coordinate_names
            labels += [f"{k}:{names[i] if i < len(names) else i}" for i in range(n_f)]
            r0, c0, j0 = r0 + n_f, c0 + p_f, j0 + m_f
        labels += [f"object:{s}" for s in obj_names]
        parts_M, parts_b = [torque, B], [tau, b_obj]
        sigma = self._sigmas(torque, g_arr, N, len(obj_names))
        if self.friction is not None:  # the tangential prior
            parts_M.append(np.broadcast_to(Wt, (N, m, n_p)))
            parts_b.append(np.zeros((N, m)))
            sigma = np.concatenate([sigma, np.full((N, m), self.tangential_sigma)], axis=1)
            labels += [f"prior:tangential {k}:{lk}" for k, lk in self.columns]
        return ObjectBalanceProblem(
            fingers=dict(problems),
            columns=self.columns,
            M=np.concatenate(parts_M, axis=1),
            b=np.concatenate(parts_b, axis=1),
            sigma=sigma,
            rows=tuple(labels),
            n_torque=n_t,
            n_object=len(obj_names),
            normal_map=Wn,
            tangential_map=Wt,
            center=np.array(center),
            weight=weight,
            plane_normal=self.plane_normal,
            single=all(p.single for p in ps),
        )

    def _sigmas(self, A: np.ndarray, g: np.ndarray, N: int, r: int) -> np.ndarray:
        """(N, R) row deviations: torques, then object forces [N] and moments [N m]."""
        ts, eq = self.torque_sigma, self.equality_ratio
        length = np.abs(A).max(axis=(1, 2), initial=0.0)
        length = np.where(np.isfinite(length) & (length > 0), length, 1.0)  # [m]
        gnorm = np.linalg.norm(g, axis=1)
        h = self.held
        n_force = 3 if self.plane_normal is None else 2
        s_force = np.maximum(h.mass_sigma * gnorm, eq * ts / length)
        s_moment = np.maximum(h.center_sigma * h.mass * gnorm, eq * ts)
        obj = np.concatenate(
            [
                np.repeat(s_force[:, None], n_force, 1),
                np.repeat(s_moment[:, None], r - n_force, 1),
            ],
            axis=1,
        )
        return np.concatenate([np.full((N, A.shape[1]), ts), obj], axis=1)

    # ------------------------------------------------------------------ solve
    def solve(self, problem: ObjectBalanceProblem) -> ObjectBalanceEstimate:
        """Non-negative weighted least squares over the stacked system, per sample.

        Raises:
            SolverError: The non-negative least-squares solver fails on a sample.
        """
        from scipy.optimize import nnls

        Mw, bw = problem.weighted
        N, _, n_p = problem.M.shape
        n_t = problem.n_torque
        n_d = n_t + problem.n_object  # data rows (the prior's follow)
        coef = np.full((N, n_p), np.nan)
        ok = np.all(np.isfinite(Mw), axis=(1, 2)) & np.all(np.isfinite(bw), axis=1)
        for i in np.flatnonzero(ok):
            try:
                coef[i] = nnls(Mw[i], bw[i], maxiter=50 * n_p)[0]
            except RuntimeError as e:
                raise SolverError(f"sample {i}: non-negative least squares failed: {e}") from e
        with np.errstate(invalid="ignore"):
            res = np.einsum("nrm,nm->nr", problem.M[:, :n_d], coef) - problem.b[:, :n_d]
        forces = coef @ problem.normal_map.T
        tangential = coef @ problem.tangential_map.T
        obj_res = res[:, n_t:]
        data = problem.M[:, :n_d]
        unit = data / np.maximum(np.linalg.norm(data, axis=2, keepdims=True), 1e-300)
        rank = np.zeros(N, int)
        cond = np.full(N, np.inf)
        if ok.any():
            rank[ok] = np.linalg.matrix_rank(unit[ok])
            cond[ok] = _linalg.condition(unit[ok])
        consistent = ok & self._consistent(problem, forces, res)
        determined = rank == n_p
        ill = ~determined | (cond > self.max_condition)
        inside = np.logical_and.reduce([p.within_limits for p in problem.fingers.values()])
        valid = ok & ~ill & consistent & inside & np.all(np.isfinite(forces), axis=1)
        result = ObjectBalanceEstimate(
            columns=problem.columns,
            forces=forces,
            tangential=tangential,
            torque_residual=res[:, :n_t],
            object_residual=obj_res,
            object_rows=problem.rows[n_t:n_d],
            consistent=consistent,
            rank=rank,
            condition=cond,
            ill_conditioned=ill,
            determined=determined,
            valid=valid,
        )
        if problem.single:
            from .._validation import unbatch

            return unbatch(result, keep=("columns", "object_rows"))
        return result

    def _consistent(self, problem, forces, res) -> np.ndarray:
        """(N,) every row within tolerance (see ``ObjectBalanceEstimate.consistent``)."""
        n_t = problem.n_torque
        n_force = 3 if problem.plane_normal is None else 2
        h = self.held
        wnorm = np.linalg.norm(problem.weight, axis=1)
        g = wnorm / h.mass if h.mass > 0 else np.zeros_like(wnorm)
        scale = np.maximum(np.nansum(forces, axis=1), wnorm)  # [N]
        pts = np.concatenate([p.points for p in problem.fingers.values()], axis=1)
        reach = np.linalg.norm(pts - problem.center[:, None, :], axis=2).max(axis=1)  # [m]
        tau = np.linalg.norm(problem.b[:, :n_t], axis=1)
        tol_t = self.fit_tol * tau + 3 * self.torque_sigma * np.sqrt(n_t)
        tol_f = self.fit_tol * scale + 3 * h.mass_sigma * g
        tol_m = self.fit_tol * scale * reach + 3 * h.center_sigma * h.mass * g
        parts = (res[:, :n_t], res[:, n_t : n_t + n_force], res[:, n_t + n_force :])
        ok = [np.linalg.norm(r, axis=1) <= t for r, t in zip(parts, (tol_t, tol_f, tol_m))]
        return np.logical_and.reduce(ok)

    def estimate(self, q, f, g=None) -> ObjectBalanceEstimate:
        """Build and solve (see :meth:`build`, :meth:`solve`)."""
        return self.solve(self.build(q, f, g))
