"""The terms of a hand whose fingers share coordinates, from its model file.

In a ``[hand]`` file of such a hand (one motor across fingers,
:attr:`Hand.shared <handmodel.model.hand.Hand.shared>`), ``[transmission] r`` and the
vectors of ``[elastic]`` run over the hand's coordinates, each once
(``hand.coordinate_names``: one value for ``finger_joint`` on a Robotiq 2F-85, not one
per finger). :func:`shared_estimator` builds the
:class:`~handmodel.estimation.shared.SharedHandEstimator` (one balance for the hand).
Without ``[elastic]`` the hand has no springs (stated by :func:`shared_estimator`'s
caller, never assumed silently).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..exceptions import HandModelError, ModelFileError
from .elastic import elastic_field

if TYPE_CHECKING:  # pragma: no cover
    from ..estimation.shared import GraspHypothesis, SharedHandEstimator
    from ..model.hand import Hand
    from .schema import ModelFile

__all__ = ["shared_estimator"]


def _check_size(mf: ModelFile, what: str, values, hand: Hand) -> None:
    if len(values) != hand.n:
        raise ModelFileError(
            f"{mf.path}: {what} has {len(values)} values; the hand has {hand.n} "
            f"coordinate(s) ({', '.join(hand.coordinate_names)}, in this order; a shared "
            "one counted once): give one value per coordinate"
        )


def shared_estimator(
    mf: ModelFile,
    hand: Hand | None = None,
    hypothesis: GraspHypothesis | None = None,
    **kwargs,
) -> SharedHandEstimator:
    """The :class:`~handmodel.estimation.shared.SharedHandEstimator` of a ``[hand]``
    file.

    Args:
        mf: The model file.
        hand: A hand already built from this file (saves a reload).
        hypothesis: A :class:`~handmodel.estimation.shared.GraspHypothesis` added by
            default, or ``None``.
        **kwargs: Passed to the estimator (``max_condition``, ``fit_tol``, ...).

    Raises:
        ModelFileError: No ``[transmission] r``, terms not of one value per hand
            coordinate, or parameters the estimator rejects (the message names the file).
    """
    from ..estimation.shared import SharedHandEstimator

    hand = mf.hand() if hand is None else hand
    if mf.r is None:
        raise ModelFileError(
            f"{mf.path}: no [transmission] table; add r = [...] (the moment arm [m] on "
            f"each of the hand's {hand.n} coordinates {', '.join(hand.coordinate_names)})"
        )
    _check_size(mf, "[transmission] r", mf.r, hand)
    elastic = None
    if mf.elastic_params is not None:
        for key, value in mf.elastic_params.items():
            if isinstance(value, tuple | list):
                _check_size(mf, f"[elastic] {key}", value, hand)
        elastic = elastic_field(mf.elastic_params)
    try:
        return SharedHandEstimator(hand, elastic, list(mf.r), hypothesis=hypothesis, **kwargs)
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: {e}") from e
