"""A whole hand under one tendon: every finger's balance solved with the same tendon force."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError, UnknownNameError
from ..model.hand import Hand
from ..terms.transmission import HandTransmission
from .estimator import ContactEstimator, Estimate, EstimationProblem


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

    def build(self, q, f, g=None) -> dict[str, EstimationProblem]:
        """``{finger: EstimationProblem}``; ``q`` the hand vector or ``{finger: q}``."""
        qs = self.hand.finger_coordinates(q)
        return {k: self.estimators[k].build(v, f, g) for k, v in qs.items()}

    def solve(self, problems: Mapping[str, EstimationProblem]) -> HandEstimate:
        """Solve every finger's problem."""
        return HandEstimate({k: self.estimators[k].solve(p) for k, p in problems.items()})

    def estimate(self, q, f, g=None) -> HandEstimate:
        """Build and solve (see :meth:`build`)."""
        return self.solve(self.build(q, f, g))
