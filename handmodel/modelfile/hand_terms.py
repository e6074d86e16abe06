"""The physics terms of a whole-hand model file, split per finger.

In a file with a ``[hand]`` table, ``[transmission] r`` and every vector of ``[elastic]``
run over the hand's independent coordinates, fingers in order (``hand.coordinate_names``,
``hand.slices``): finger ``k`` takes entries ``hand.slices[k]``. Scalars (``ks``) apply to
every finger. :func:`hand_estimator` builds the
:class:`~handmodel.estimation.hand.HandEstimator` (one tendon force for all fingers).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import HandModelError, ModelFileError
from .elastic import elastic_field

if TYPE_CHECKING:  # pragma: no cover
    from ..estimation.hand import HandEstimator
    from ..model.hand import Hand
    from .schema import ModelFile

__all__ = ["hand_estimator", "split_elastic", "split_transmission"]


def _check_size(mf: ModelFile, what: str, values, hand: Hand) -> None:
    if len(values) != hand.n:
        order = ", ".join(f"{k} {f.n}" for k, f in hand.fingers.items())
        raise ModelFileError(
            f"{mf.path}: {what} has {len(values)} values; the hand has {hand.n} coordinates "
            f"({order}, in this order): give one value per coordinate"
        )


def split_transmission(mf: ModelFile, hand: Hand) -> dict[str, tuple[float, ...]]:
    """``{finger: r}`` [m] from ``[transmission] r`` over the hand's coordinates.

    Raises:
        ModelFileError: No ``[transmission] r``, or not one value per coordinate.
    """
    if mf.r is None:
        raise ModelFileError(
            f"{mf.path}: no [transmission] table; add r = [...] (the tendon moment arm "
            f"on each of the hand's {hand.n} coordinates [m])"
        )
    _check_size(mf, "[transmission] r", mf.r, hand)
    r = np.asarray(mf.r, float)
    return {k: tuple(float(x) for x in r[s]) for k, s in hand.slices.items()}


def split_elastic(mf: ModelFile, hand: Hand, params: Mapping[str, Any] | None = None):
    """``{finger: [elastic] table}`` from a table over the hand's coordinates (default:
    the file's).

    Raises:
        ModelFileError: No ``[elastic]`` table, or a vector not of one value per
            coordinate.
    """
    params = mf.elastic_params if params is None else params
    if params is None:
        raise ModelFileError(
            f"{mf.path}: no [elastic] table; calibrate one (handmodel calibrate) and pass "
            "it with --params, or add it to the model file"
        )
    if params.get("type") == "custom" and len(hand.fingers) > 1:
        raise ModelFileError(
            f"{mf.path}: [elastic] type = 'custom' is one function of the whole hand's "
            f"{hand.n} coordinates; it cannot be split per finger (each finger is "
            "estimated alone): use it with a single finger's file, or a hand whose fingers "
            "share coordinates (solved as one balance)"
        )
    out: dict[str, dict[str, Any]] = {k: {} for k in hand.fingers}
    for key, value in params.items():
        if isinstance(value, tuple | list):
            _check_size(mf, f"[elastic] {key}", value, hand)
            for k, s in hand.slices.items():
                out[k][key] = tuple(value[s])
        else:
            for k in hand.fingers:
                out[k][key] = value
    return out


def join_elastic(tables: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """One ``[elastic]`` table over the hand from ``{finger: table}`` (the inverse of
    :func:`split_elastic`; scalars must agree across fingers).

    Raises:
        ModelFileError: The fingers' tables differ in type, keys or scalar values.
    """
    items = list(tables.items())
    first = dict(items[0][1])
    out: dict[str, Any] = {}
    for key, value in first.items():
        if isinstance(value, tuple | list):
            out[key] = [float(v) for _, t in items for v in t[key]]
            continue
        for name, t in items:
            if t.get(key) != value:
                raise ModelFileError(
                    f"[elastic] {key}: finger {name!r} has {t.get(key)!r}, "
                    f"finger {items[0][0]!r} {value!r}; one value is written for the hand"
                )
        out[key] = value
    return out


def hand_estimator(
    mf: ModelFile, method: str = "paper", hand: Hand | None = None, **kwargs
) -> HandEstimator:
    """The :class:`~handmodel.estimation.hand.HandEstimator` of a ``[hand]`` file.

    Args:
        mf: The model file.
        method: A registered method (:mod:`handmodel.estimation.methods`).
        hand: A hand already built from this file (saves a reload).
        **kwargs: Passed to every finger's estimator.

    Raises:
        ParameterError: An unknown method (the message lists the registered ones).
        ModelFileError: No ``[hand]``, ``[elastic]`` or ``[transmission]`` table, terms
            not of one value per coordinate, or parameters the estimator rejects.
    """
    from ..estimation.hand import HandEstimator
    from ..estimation.methods import get_method

    get_method(method)  # an unknown method is the caller's error, not the file's
    hand = mf.hand() if hand is None else hand
    r = split_transmission(mf, hand)
    tables = split_elastic(mf, hand)
    try:
        fields = {k: elastic_field(t) for k, t in tables.items()}
        return HandEstimator(hand, fields, r, method, **kwargs)
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: {e}") from e
