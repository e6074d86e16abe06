"""The ``[elastic]`` table of model and parameters files, and the field it describes.

Three fields have a table form: the paper's SoftHand ligament (``type =
"softhand_ligament"``: ``k`` [N/m], ``P`` [-], ``R`` [m], ``beta`` [rad], ``ks`` [1/rad]),
a linear spring (``type = "linear_spring"``: ``k`` [N m/rad], ``q0`` [rad]) and a user's
function (``type = "custom"``: ``callable = "package.module:function"``, ``n``, optional
``jacobian``, ``step`` and ``[elastic.params]``; :mod:`handmodel.modelfile.custom`).
:func:`elastic_params` validates a table, :func:`elastic_field` builds its field and
:func:`elastic_table` writes a field back as a table.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..exceptions import HandModelError, ModelFileError
from ._checks import floats, number
from .custom import custom_field, custom_params, custom_table

__all__ = ["ELASTIC_TYPES", "elastic_field", "elastic_params", "elastic_table"]

#: The elastic fields a model file can describe.
ELASTIC_TYPES = ("softhand_ligament", "linear_spring", "custom")
_MODEL_KEYS = {"urdf", "name", "gravity", "phalanges", "tip", "package_dirs", "ignore_mimic"}
#: Keys of ``[elastic]``, per type: (required, allowed).
_ELASTIC_KEYS = {
    "softhand_ligament": (("k", "P", "R", "beta"), ("k", "P", "R", "beta", "ks")),
    "linear_spring": (("k",), ("k", "q0")),
}


def elastic_params(tab: Mapping, where: str) -> dict[str, Any]:
    """A validated ``[elastic]`` table: ``type`` and tuples of floats (``ks`` a float)."""
    if not isinstance(tab, Mapping):
        raise ModelFileError(
            f"{where}: [elastic] must be a table (type = ..., k = [...] ...), got {tab!r}"
        )
    kind = tab.get("type", "softhand_ligament")
    if not isinstance(kind, str) or kind not in ELASTIC_TYPES:
        raise ModelFileError(
            f"{where}: [elastic] type = {kind!r} is not known; use one of "
            + ", ".join(repr(t) for t in ELASTIC_TYPES)
        )
    if kind == "custom":
        return custom_params(tab, where)
    need, allowed = _ELASTIC_KEYS[kind]
    missing = [k for k in need if k not in tab]
    if missing:
        raise ModelFileError(
            f"{where}: [elastic] of type {kind!r} is missing {', '.join(missing)} (SI: k "
            "[N/m], P [-], R [m], beta [rad])"
        )
    out: dict[str, Any] = {"type": kind}
    for k, v in tab.items():
        if k == "type":
            continue
        if k not in allowed:
            raise ModelFileError(
                f"{where}: unknown key {k!r} in [elastic] of type {kind!r}; "
                f"keys: {', '.join(allowed)}"
            )
        if k == "ks":
            out[k] = number(v, f"{where}: [elastic] ks (one value for every joint)", "1/rad")
        else:
            out[k] = floats(v, f"{where}: [elastic] {k}")
    return out


def elastic_field(params: Mapping[str, Any]):
    """The elastic field described by a validated ``[elastic]`` table.

    Raises:
        ModelFileError: The parameters are out of range.
    """
    from ..terms.elastic import LinearSpring, SoftHandLigament

    if params["type"] == "custom":
        return custom_field(params)
    try:
        if params["type"] == "softhand_ligament":
            return SoftHandLigament(
                params["k"], params["P"], params["R"], params["beta"], params.get("ks", 80.0)
            )
        return LinearSpring(params["k"], params.get("q0", 0.0))
    except HandModelError as e:
        raise ModelFileError(f"[elastic]: {e}") from e


def elastic_table(elastic) -> dict[str, Any]:
    """The ``[elastic]`` table of a :class:`SoftHandLigament`, :class:`LinearSpring` or
    :class:`CustomField` (see :func:`~handmodel.modelfile.custom.custom_table`).

    Raises:
        ModelFileError: Another kind of field (it has no table form), or a custom field
            whose functions have no importable name.
    """
    from ..terms.elastic import CustomField, LinearSpring, SoftHandLigament

    if isinstance(elastic, CustomField):
        return custom_table(elastic)

    if isinstance(elastic, SoftHandLigament):
        return {
            "type": "softhand_ligament",
            "k": [float(x) for x in elastic.k],
            "P": [float(x) for x in elastic.P],
            "R": [float(x) for x in elastic.R],
            "beta": [float(x) for x in elastic.beta],
            "ks": float(elastic.ks),
        }
    if isinstance(elastic, LinearSpring):
        return {
            "type": "linear_spring",
            "k": [float(x) for x in elastic.k],
            "q0": [float(x) for x in elastic.q0],
        }
    raise ModelFileError(
        f"only SoftHandLigament, LinearSpring and CustomField can be written to a model file, got "
        f"{type(elastic).__name__}"
    )
