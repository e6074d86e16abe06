"""Contact forces of fingers that share coordinates: one balance for the whole hand.

When a rigid coupling ties several fingers' joints to one master (one motor across
fingers, :attr:`Hand.shared <handmodel.model.hand.Hand.shared>`: the Robotiq 2F-85 and
2F-140 move both fingers with ``finger_joint``), the balance of that coordinate involves
every one of those fingers' contacts, so the fingers cannot be estimated one by one. The
hand-level balance, over the hand's independent coordinates ``q`` (n,), is::

    J_hand^T(q) lambda = tau_hand,     tau_hand = r f - E(q) - G(q)   [N m]

with ``J_hand^T`` (n, m) the fingers' contact maps stacked
(:func:`handmodel.model.shared.stack`; ``n_k^T J_full,k(q_full) S`` for contact ``k``),
``lambda`` (m,) the normal force of every phalanx of every finger on the object [N],
fingers in order, and ``G = S^T g_full`` the gravity of every body of the hand on the
hand coupling ``S`` (Pinocchio's sign). :meth:`SharedHandEstimator.build` returns that
system (an :class:`~handmodel.estimation.problem.EstimationProblem`) for inspection;
:meth:`SharedHandEstimator.solve` solves it.

With fewer coordinates than contacts (a one-motor gripper: one coordinate, six phalanges
on a Robotiq) the torques cannot split the load: the estimate is flagged
``underdetermined`` and not ``valid``, and reports what the torques do determine:

* ``Estimate.forces``: each force the torques determine, and NaN where they do not
  (never one solution picked silently, as the forces file ``handmodel estimate`` writes);
  ``Estimate.force_range`` the least and greatest force of each phalanx over every
  non-negative solution (linear programmes, :mod:`handmodel.estimation.stops`, which also
  takes the reactions of coordinates on a joint stop as unknowns); ``determined`` marks
  the forces every solution shares;
* ``SharedDetails.nnls_forces``: one non-negative solution (non-negative least squares),
  by that explicit name: where forces are free it is one point of the ranges, not what
  the torques say;
* :class:`SharedDetails`: the minimum-norm solution ``J_hand^{-T,+} tau`` (signs free)
  and the projector on the null space of ``J_hand^T``: every solution is
  ``min_norm + null_projector z``.

An explicit, added hypothesis makes a gripper's grasp determined
(:class:`GraspHypothesis`): one contact per finger, on a named phalanx (default: its
distal one) at its default contact point and normal, no force elsewhere, and the held
object in balance under the contact forces and a known load (its weight; default
negligible). On a two-finger parallel gripper it says the grasp forces are equal and
opposite; with the joint balance that fixes them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _linalg
from .._validation import as_batch, as_real, as_tendon_force, as_vectors
from ..exceptions import FingerError, InputError, ParameterError, UnknownNameError
from ..model.hand import Hand
from ..model.shared import hand_limits, stack
from ..terms.elastic import field_size
from ..terms.transmission import HandTransmission, Transmission, checked_transmission
from . import stops
from .problem import Estimate, EstimationProblem

__all__ = ["GraspHypothesis", "SharedDetails", "SharedHandEstimator"]


@dataclass(frozen=True)
class GraspHypothesis:
    """An added hypothesis for a grasp of one object: what makes a gripper determined.

    It states:

    1. each named finger touches the object at one point only, on one phalanx (``pads``;
       default: every finger, on its distal phalanx), at that phalanx's contact point and
       along its contact normal (the paper's H1*, H2* on that phalanx); every other
       phalanx carries no force;
    2. the object is in quasi-static balance under those forces and ``load``:
       ``sum_k lambda_k n_k + load = 0`` (base frame [N]); ``load`` is the rest of the
       external force on the object (its weight ``m g``), default 0: negligible against
       the grasp forces.

    On a two-finger parallel gripper (pads facing each other) item 2 says the two grasp
    forces are equal and opposite, and the joint balance then fixes their magnitude.

    Attributes:
        pads: ``{finger: phalanx link}``, or finger names (each on its distal
            phalanx); ``None``: every finger on its distal phalanx.
        load: (3,) external force on the object other than the contacts, base frame [N].

    Raises:
        ParameterError: ``load`` is not three finite numbers, or ``pads`` is empty or
            not names.
    """

    pads: Mapping[str, str] | Sequence[str] | None = None
    load: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        load = np.asarray(self.load, dtype=float) if _is_numbers(self.load) else None
        if load is None or load.shape != (3,) or not np.all(np.isfinite(load)):
            raise ParameterError(
                f"load must be three finite numbers [N] (the object's weight, base frame), "
                f"got {self.load!r}"
            )
        object.__setattr__(self, "load", tuple(float(x) for x in load))
        pads = self.pads
        if pads is not None:
            if isinstance(pads, str) or not isinstance(pads, (Mapping, Sequence)) or not pads:
                raise ParameterError(
                    f"pads must be {{finger: link}} or a list of finger names, got {pads!r}"
                )
            if isinstance(pads, Mapping):
                pads = {str(k): str(v) for k, v in pads.items()}
            else:
                pads = tuple(str(k) for k in pads)
            object.__setattr__(self, "pads", pads)

    def columns(self, hand: Hand) -> tuple[int, ...]:
        """The columns of the hand's contact map (phalanges, fingers in order) the
        hypothesis keeps.

        Raises:
            UnknownNameError: A finger or phalanx the hand does not have.
        """
        offsets, start = {}, 0
        for k, f in hand.fingers.items():
            offsets[k] = start
            start += f.m
        if self.pads is None:
            chosen = {k: f.phalanges[-1] for k, f in hand.fingers.items()}
        elif isinstance(self.pads, Mapping):
            chosen = dict(self.pads)
        else:
            chosen = {}
            for k in self.pads:
                chosen[k] = hand.finger(k).phalanges[-1]
        out = []
        for k, link in chosen.items():
            finger = hand.finger(k)
            if link not in finger.phalanges:
                raise UnknownNameError(
                    "phalanx", link, finger.phalanges, f"of finger {k!r} in pads="
                )
            out.append(offsets[k] + finger.phalanges.index(link))
        return tuple(sorted(out))


@dataclass(frozen=True)
class SharedDetails:
    """What the hand-level estimate adds (:attr:`Estimate.details`).

    Attributes:
        columns: ``(finger, phalanx link)`` of each force, fingers in order.
        min_norm: (N, m) minimum-norm solution of ``J_hand^T lambda = tau`` [N] (signs
            not constrained; with a hypothesis, of the augmented system).
        null_projector: (N, m, m) orthogonal projector on the null space of the system
            solved: every exact solution is ``min_norm + null_projector @ z``.
        rank: (N,) rank of the system solved (``m`` where it determines every force).
        hypothesis: The :class:`GraspHypothesis` used, or ``None``.
        balance: (N, 3) ``sum_k forces_k n_k + load`` [N], what the forces leave of the
            object's balance (``None`` without a hypothesis).
        consistent: (N,) the forces explain the system (torques, and with a hypothesis
            the object's balance) within the estimator's ``fit_tol``: a hypothesis that
            does not hold shows here.
        nnls_forces: (N, m) one non-negative solution [N] (non-negative least squares,
            with the stop reactions): ``Estimate.forces`` where they are determined,
            and one point of ``Estimate.force_range`` where they are not (NaN where the
            sample was not solved). Every solution leaves the same ``residual``.
    """

    columns: tuple[tuple[str, str], ...]
    min_norm: np.ndarray
    null_projector: np.ndarray
    rank: np.ndarray
    hypothesis: GraspHypothesis | None
    balance: np.ndarray | None
    consistent: np.ndarray
    nnls_forces: np.ndarray | None = None

    def null_basis(self, sample: int = 0) -> np.ndarray:
        """(m, m - rank) orthonormal basis of the null space at one sample (the sample
        index is ignored on a one-sample estimate)."""
        P = self.null_projector
        w, v = np.linalg.eigh(P if P.ndim == 2 else P[sample])
        return v[:, w > 0.5]


class SharedHandEstimator:
    """Contact forces of a hand whose fingers share coordinates, solved together.

    Args:
        hand: The hand (any hand; its :attr:`~handmodel.model.hand.Hand.shared`
            coordinates are why this estimator exists).
        elastic: An elastic field over the hand's coordinates (``hand.n`` of them, or
            one that broadcasts), ``E(q)`` [N m]; ``None``: no springs.
        transmission: The moment arms ``r`` (n,) [m] on the hand's coordinates, a
            :class:`~handmodel.Transmission`, or a
            :class:`~handmodel.terms.transmission.HandTransmission` (each shared
            coordinate's arm must agree between its fingers). For a motor that applies
            a torque to the coordinate directly, ``r = 1`` and ``f`` the torque [N m].
        hypothesis: A :class:`GraspHypothesis` to add by default (see :meth:`solve`).
        max_condition: Systems with a larger condition number are flagged.
        clip_tol: Minimum-norm components below ``-clip_tol`` [N] are reported as
            ``clipped``.
        limit_tol: A coordinate within this of a limit [rad] is on a joint stop, its
            reaction an unknown (:mod:`handmodel.estimation.stops`).
        fit_tol: Relative tolerance of ``SharedDetails.consistent``.

    Attributes:
        hand, transmission, elastic, hypothesis: As given.
        columns: ``(finger, phalanx link)`` of each force, fingers in order.
        lower, upper: (n,) limits of each hand coordinate [rad], the tightest over the
            fingers that have it.

    Raises:
        ParameterError: Missing or mismatched moment arms or elastic field, or a
            tolerance that is not a finite positive number.
        UnknownNameError: A :class:`HandTransmission` without every finger.
    """

    def __init__(
        self,
        hand: Hand,
        elastic=None,
        transmission=None,
        *,
        hypothesis: GraspHypothesis | None = None,
        max_condition: float = 1e6,
        clip_tol: float = 1e-9,
        limit_tol: float = 1e-6,
        fit_tol: float = 1e-6,
    ) -> None:
        from ..model.backends.pinocchio import PinocchioBackend

        for name, v in (("clip_tol", clip_tol), ("limit_tol", limit_tol), ("fit_tol", fit_tol)):
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} must be a finite number >= 0, got {v!r}")
        if not max_condition > 1:
            raise ParameterError(f"max_condition must be > 1, got {max_condition!r}")
        if hypothesis is not None and not isinstance(hypothesis, GraspHypothesis):
            raise ParameterError(f"hypothesis must be a GraspHypothesis, got {hypothesis!r}")
        self.hand = hand
        self.transmission = _hand_arms(hand, transmission)
        if elastic is not None and field_size(elastic) not in (1, hand.n):
            raise ParameterError(
                f"the elastic field is defined for {field_size(elastic)} coordinates but the "
                f"hand has {hand.n} {list(hand.coordinate_names)}"
            )
        self.elastic = elastic
        self.hypothesis = hypothesis
        if hypothesis is not None:
            hypothesis.columns(hand)  # names checked now
        self.max_condition = float(max_condition)
        self.clip_tol, self.limit_tol, self.fit_tol = float(clip_tol), float(limit_tol), fit_tol
        self.columns = tuple((k, p) for k, f in hand.fingers.items() for p in f.phalanges)
        self.lower, self.upper = hand_limits(hand.fingers, hand.indices, hand.n)
        self._weight = PinocchioBackend(hand.robot, hand.coupling, ())

    # ------------------------------------------------------------------ build
    def build(self, q, f, g=None) -> EstimationProblem:
        """The hand's system ``J_hand^T lambda = tau_hand`` for the samples.

        Args:
            q: The hand's coordinates (n,) or (N, n) [rad], or ``{finger: q_f}`` (shared
                coordinates given alike by every finger that has them).
            f: Tendon (motor) force [N], a scalar or (N,).
            g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None``: none.

        Returns:
            An :class:`EstimationProblem` over the hand: ``A`` (N, n, m) the stacked
            contact map [m], ``tau``, ``elastic``, ``gravity`` (N, n) [N m] (``gravity``
            is ``S^T g_full`` over every body of the hand), ``points`` and
            ``directions`` (N, m, 3), columns as :attr:`columns`.

        Raises:
            InputError: Wrong shapes, NaN/inf, or fingers that disagree on a shared
                coordinate.
        """
        hand = self.hand
        if isinstance(q, Mapping):
            q = hand.join_q(q)
        arr, single = as_batch(q, hand.n, "q")
        N = len(arr)
        f_arr = as_tendon_force(f, N)
        maps, points, dirs, inside = {}, [], [], np.ones(N, bool)
        for k, finger in hand.fingers.items():
            qk = arr[:, hand.indices[k]]
            with np.errstate(over="ignore", invalid="ignore"):
                cp = finger.contact_problem(qk)
            maps[k] = cp.A
            if cp.points is None or cp.directions is None:
                raise FingerError(f"finger {k!r}: its contact problem has no contact points")
            points.append(cp.points)
            dirs.append(cp.directions)
            inside &= np.asarray(finger.within_limits(qk), bool).reshape(N)
        A = stack(maps, hand.indices, hand.n)
        G = np.zeros((N, hand.n)) if g is None else self._weight.gravity(arr, _gravity(g, N))
        E = np.zeros((N, hand.n))
        if self.elastic is not None:
            E = np.broadcast_to(np.asarray(self.elastic.torque(arr), float), (N, hand.n))
        tau = self.transmission.torque(f_arr) - E - G
        cond = np.full(N, np.inf)
        finite = np.all(np.isfinite(A), axis=(1, 2))
        cond[finite] = _linalg.condition(A[finite])
        return EstimationProblem(
            q=arr,
            f=f_arr,
            A=A,
            tau=tau,
            elastic=np.array(E),
            gravity=G,
            points=np.concatenate(points, axis=1),
            directions=np.concatenate(dirs, axis=1),
            condition=cond,
            within_limits=inside,
            single=single,
        )

    # ------------------------------------------------------------------ solve
    def solve(self, problem: EstimationProblem, hypothesis=...) -> Estimate:
        """Solve a built problem: what the torques determine, or, with a hypothesis,
        the forces it makes determined.

        Args:
            problem: From :meth:`build`.
            hypothesis: A :class:`GraspHypothesis`, ``None`` for none; default: the
                estimator's.

        Returns:
            An :class:`Estimate` over every phalanx of every finger (:attr:`columns`):
            ``forces`` [N] where the system determines them and NaN where it does not,
            ``force_range`` (N, m, 2) the bounds of each force over every non-negative
            solution, ``determined`` the forces they share,
            ``underdetermined`` where the system solved does not fix every force,
            ``valid`` where it does, within limits and ``consistent``; ``raw`` is the
            minimum-norm solution; ``details`` a :class:`SharedDetails`.

        The force ranges take two linear programmes per phalanx and sample where the
        system leaves forces free (milliseconds per sample,
        ``benchmarks/bench_shared.py``); a determined system needs none.
        """
        hyp = self.hypothesis if hypothesis is ... else hypothesis
        A, tau, dirs = problem.A, problem.tau, problem.directions
        N, n, m = A.shape
        at = stops.at_limit(problem.q, self.lower, self.upper, self.limit_tol)
        cols = np.arange(m) if hyp is None else np.array(hyp.columns(self.hand), int)
        M, rhs, codes = A[:, :, cols], tau, at
        if hyp is not None:  # the object's balance, rows scaled to the contact map [m]
            w = np.abs(A).max(axis=(1, 2), initial=0.0)
            w = np.where(w > 0, w, 1.0)[:, None, None]
            balance_rows = w * np.swapaxes(dirs[:, cols, :], 1, 2)  # (N, 3, k)
            M = np.concatenate([M, balance_rows], axis=1)
            rhs = np.concatenate([tau, -w[:, :, 0] * np.asarray(hyp.load)], axis=1)
            codes = np.concatenate([at, np.zeros((N, 3), at.dtype)], axis=1)
        k = len(cols)
        forces, span = np.full((N, m), np.nan), np.full((N, m, 2), np.nan)
        determined = np.zeros((N, m), bool)
        reaction = np.zeros((N, n))
        rest = np.setdiff1d(np.arange(m), cols)
        forces[:, rest] = span[:, rest] = 0.0  # no force there, by the hypothesis
        determined[:, rest] = True
        min_norm = np.zeros((N, m))
        proj = np.zeros((N, m, m))
        rank = np.zeros(N, int)
        cond = np.full(N, np.inf)
        fit = np.zeros(N, bool)
        ok = np.all(np.isfinite(M), axis=(1, 2)) & np.all(np.isfinite(rhs), axis=1)
        rows = np.flatnonzero(ok)
        if len(rows):
            Mr = M[rows]
            pinv = np.linalg.pinv(Mr)
            sub = np.einsum("nij,nj->ni", pinv, rhs[rows])
            min_norm[np.ix_(rows, cols)] = sub
            P = np.eye(k) - pinv @ Mr
            proj[np.ix_(rows, cols, cols)] = P
            rank[rows] = np.linalg.matrix_rank(Mr)
            cond[rows] = _linalg.condition(Mr)
            st = stops.solve_at_stops(Mr, rhs[rows], codes[rows])
            forces[np.ix_(rows, cols)] = st.forces
            span[np.ix_(rows, cols)] = np.stack([st.lower, st.upper], axis=-1)
            determined[np.ix_(rows, cols)] = st.determined
            reaction[rows] = st.reaction[:, :n]
            scale = np.maximum(np.linalg.norm(rhs[rows], axis=1), 1e-300)
            fit[rows] = np.linalg.norm(st.residual, axis=1) <= self.fit_tol * scale
        with np.errstate(invalid="ignore"):
            residual = np.einsum("nij,nj->ni", A, forces) - reaction - tau
        balance = None
        if hyp is not None:
            balance = np.einsum("nk,nkj->nj", forces, dirs) + np.asarray(hyp.load)
        solution, forces = forces, np.where(determined, forces, np.nan)
        under = rank < k
        ill = under | (cond > self.max_condition)
        if hyp is None:
            ill |= n != m
        details = SharedDetails(self.columns, min_norm, proj, rank, hyp, balance, fit, solution)
        result = Estimate(
            method="shared" if hyp is None else "shared+grasp",
            forces=forces,
            raw=min_norm,
            tau=tau,
            residual=residual,
            condition=cond,
            ill_conditioned=ill,
            out_of_limits=~problem.within_limits,
            clipped=min_norm < -self.clip_tol,
            valid=~ill & problem.within_limits & ok & fit & np.all(determined, axis=1),
            points=problem.points,
            directions=dirs,
            details=details,
            at_limit=at,
            determined=determined,
            reaction=reaction,
            force_range=span,
            underdetermined=under,
        )
        if problem.single:
            from .estimator import _unbatch

            return _unbatch(result)
        return result

    def estimate(self, q, f, g=None, hypothesis=...) -> Estimate:
        """Build and solve (see :meth:`build` and :meth:`solve`)."""
        return self.solve(self.build(q, f, g), hypothesis)

    def per_finger(self, values) -> dict[str, np.ndarray]:
        """``{finger: values[..., its columns]}`` for an array over :attr:`columns`
        (``Estimate.forces``, ``force_range[..., 0]``, ...)."""
        arr = np.asarray(values)
        out, start = {}, 0
        for k, f in self.hand.fingers.items():
            out[k] = arr[..., start : start + f.m]
            start += f.m
        return out


# ---------------------------------------------------------------------- helpers
def _is_numbers(x) -> bool:
    try:
        as_real(x, "load")
    except InputError:
        return False
    return True


def _gravity(g, N: int) -> np.ndarray:
    """Validated gravity: (3,) or (N, 3) [m/s^2]."""
    arr = as_real(g, "g")
    return as_batch(arr, 3, "g")[0][0] if arr.ndim == 1 else as_vectors(arr, N, "g")


def _hand_arms(hand: Hand, transmission) -> Transmission:
    """The moment arms on the hand's coordinates (n,) [m]."""
    if transmission is None:
        raise ParameterError(
            f"give the moment arms: r of shape ({hand.n},) [m] on the hand's coordinates "
            f"{list(hand.coordinate_names)}, or a HandTransmission (hand.transmission(rho))"
        )
    if isinstance(transmission, (HandTransmission, Mapping)):
        tr = (
            transmission
            if isinstance(transmission, HandTransmission)
            else HandTransmission(transmission)
        )
        r = np.full(hand.n, np.nan)
        owner: dict[int, str] = {}
        for k in hand.fingers:
            if k not in tr.arms:
                raise UnknownNameError("finger", k, tr.arms, "the transmission needs every finger")
            arms = tr.arms[k].r
            if len(arms) != hand.fingers[k].n:
                raise ParameterError(
                    f"finger {k!r} has {hand.fingers[k].n} coordinates but {len(arms)} moment arms"
                )
            for i, a in zip(hand.indices[k], arms):
                i = int(i)
                if i in owner and abs(r[i] - a) > 1e-12 * max(1.0, abs(a)):
                    raise ParameterError(
                        f"coordinate {hand.coordinate_names[i]!r} is shared by fingers "
                        f"{owner[i]!r} and {k!r}, whose moment arms differ ({r[i]:g} vs "
                        f"{a:g} m): give one arm per hand coordinate, r of shape ({hand.n},)"
                    )
                r[i], owner[i] = a, owner.get(i, k)
        return Transmission(r)
    return checked_transmission(transmission, hand.n, "hand", hand.coordinate_names)
