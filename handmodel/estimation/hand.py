"""A whole hand under one tendon: every finger's balance solved with the same tendon force."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._validation import as_batch, as_tendon_force
from ..exceptions import ParameterError, UnknownNameError
from ..model.hand import Hand
from ..terms.transmission import HandTransmission
from .estimator import ContactEstimator, Estimate, EstimationProblem, _unbatch, gravity_input


# ---------------------------------------------------------------------- estimator
@dataclass(frozen=True)
class HandEstimate:
    """Per-finger estimates under one tendon force.

    Attributes:
        fingers: ``{finger: Estimate}``.
    """

    fingers: Mapping[str, Estimate]

    def __getitem__(self, finger: str) -> Estimate:
        try:
            return self.fingers[finger]
        except KeyError:
            raise UnknownNameError("finger", finger, self.fingers) from None

    @property
    def forces(self) -> np.ndarray:
        """(N, m_total) or (m_total,) normal forces of every phalanx, fingers in order [N]."""
        return np.concatenate([e.forces for e in self.fingers.values()], axis=-1)

    @property
    def valid(self) -> np.ndarray:
        """Every finger's estimate is valid (per sample)."""
        return np.logical_and.reduce([np.asarray(e.valid) for e in self.fingers.values()])

    @property
    def underdetermined(self) -> tuple[str, ...]:
        """The fingers with fewer coordinates than phalanges: their per-phalanx forces
        are not determined (see :class:`HandEstimator`'s ``underdetermined``)."""
        return tuple(k for k, e in self.fingers.items() if np.any(e.underdetermined))

    @property
    def residual_norm(self) -> np.ndarray:
        """Norm of every finger's residual together, per sample [N m]."""
        r = np.concatenate([e.residual for e in self.fingers.values()], axis=-1)
        return np.linalg.norm(r, axis=-1)


class HandEstimator:
    """One :class:`~handmodel.ContactEstimator` per finger, one tendon force for all.

    Args:
        hand: The hand.
        elastic: ``{finger: field}``, one field for every finger, or ``None``.
        transmission: A :class:`HandTransmission` or ``{finger: r}`` [m].
        method: Passed to every finger's estimator (:mod:`handmodel.estimation.methods`).
        underdetermined: The method for the fingers with fewer coordinates than
            phalanges (coupled fingers), whose per-phalanx forces the torques cannot
            determine: ``"resultant"`` (default: one normal force per finger, with its
            line of action when the finger has two or more coordinates, in
            ``Estimate.details``); ``None``: ``method`` for them too. Their estimates
            are flagged ``underdetermined`` and not ``valid`` either way.
        **kwargs: Passed to :class:`~handmodel.ContactEstimator`.

    Raises:
        ParameterError, UnknownNameError: A finger's parameters are missing or do not
            match its coordinates, or fingers share a coordinate (``hand.shared``: use
            :class:`~handmodel.estimation.shared.SharedHandEstimator`).
    """

    def __init__(
        self,
        hand: Hand,
        elastic=None,
        transmission=None,
        method="paper",
        *,
        underdetermined: str | None = "resultant",
        **kwargs,
    ):
        if transmission is None:
            raise ParameterError(
                "give the tendon moment arms: a HandTransmission (hand.transmission(rho)) "
                "or {finger: r}"
            )
        if hand.shared:
            c, names = next(iter(hand.shared.items()))
            raise ParameterError(
                f"coordinate {c!r} is shared by fingers {', '.join(names)} (one motor "
                "across fingers): its balance involves all their contacts, so the fingers "
                "cannot be estimated one by one; use "
                "handmodel.SharedHandEstimator(hand, elastic, transmission)"
            )
        tr = (
            transmission
            if isinstance(transmission, HandTransmission)
            else HandTransmission(transmission)
        )
        self.hand = hand
        self.transmission = tr
        self.estimators: dict[str, ContactEstimator] = {}
        for k, f in hand.fingers.items():
            if k not in tr.arms:
                raise UnknownNameError("finger", k, tr.arms, "the transmission needs every finger")
            if isinstance(elastic, Mapping):
                if k not in elastic:
                    raise UnknownNameError("finger", k, elastic, "elastic needs every finger")
                e = elastic[k]
            else:
                e = elastic
            own = method if underdetermined is None or f.n >= f.m else underdetermined
            self.estimators[k] = ContactEstimator(f, e, tr.arms[k], own, **kwargs)
        extra = set(tr.arms) - set(hand.fingers)
        if extra:
            raise UnknownNameError("finger", sorted(extra)[0], hand.fingers)
        self._group = None

    def build(self, q, f, g=None) -> dict[str, EstimationProblem]:
        """``{finger: EstimationProblem}``; ``q`` the hand vector or ``{finger: q}``."""
        qs = self.hand.finger_coordinates(q)
        return {k: self.estimators[k].build(v, f, g) for k, v in qs.items()}

    def solve(self, problems: Mapping[str, EstimationProblem]) -> HandEstimate:
        """Solve every finger's problem."""
        return HandEstimate({k: self.estimators[k].solve(p) for k, p in problems.items()})

    @property
    def compiled(self) -> tuple[str, ...]:
        """The fingers :meth:`estimate` runs through one call of the compiled kernel
        (:mod:`handmodel.estimation.fused`: those whose estimator has ``kernel ==
        "numba"``); the others run their own estimator."""
        return tuple(k for k, e in self.estimators.items() if e.kernel == "numba")

    def estimate(self, q, f, g=None) -> HandEstimate:
        """Build and solve (see :meth:`build`); the :attr:`compiled` fingers in one call
        of the compiled kernel, with the same results to round-off."""
        fast = self.compiled
        if not fast:
            return self.solve(self.build(q, f, g))
        qcat, qs, single = _joined(self.hand, q, fast)
        N = len(qcat)
        f_arr, gs = as_tendon_force(f, N), gravity_input(g, N)
        group = self.fused_group()
        if not group.supports(gs):
            return self.solve(self.build(q, f, g))
        ests = dict(zip(fast, group.estimates(qcat, f_arr, gs)))
        out = {}
        for k, est in self.estimators.items():
            if k in ests:
                out[k] = _unbatch(ests[k]) if single else ests[k]
            else:
                out[k] = est.estimate(qs[k][0] if single else qs[k], f, g)
        return HandEstimate(out)

    def fused_group(self):
        """The :class:`~handmodel.estimation.fused.FusedGroup` of the :attr:`compiled`
        fingers, in hand order (built on first use, rebuilt if an estimator changed)."""
        from .fused import FusedGroup

        ests = [self.estimators[k] for k in self.compiled]
        if self._group is None or not self._group.matches(ests):
            self._group = FusedGroup(ests)
        self._group.estimators = tuple(ests)  # their current thresholds
        return self._group


def _joined(hand: Hand, q, names) -> tuple[np.ndarray, dict[str, np.ndarray], bool]:
    """The validated (N, sum n) coordinates of the fingers ``names``, in that order
    [rad] (the hand vector itself when they are its consecutive columns), every
    finger's (N, n_f) coordinates, and whether one posture was given."""
    if isinstance(q, Mapping):
        qs, single = hand._per_finger(q)
        return np.concatenate([qs[k] for k in names], axis=1), qs, single
    arr, single = as_batch(q, hand.n, "q")
    qs = {k: arr[:, sl] for k, sl in hand.slices.items()}
    order = np.concatenate([hand.indices[k] for k in names])
    if np.array_equal(order, np.arange(hand.n)):
        return arr, qs, single
    return np.concatenate([qs[k] for k in names], axis=1), qs, single
