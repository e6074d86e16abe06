"""Validation of model-file values: numbers, tables, tips, inertials, roles, contacts.

Every check raises :class:`~handmodel.exceptions.ModelFileError` naming the file, the
table and the key (``where``), and the expected form with its SI unit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..exceptions import HandModelError, ModelFileError

#: Keys of the ``[model]`` table.
_MODEL_KEYS = {
    "urdf",
    "name",
    "gravity",
    "phalanges",
    "tip",
    "package_dirs",
    "ignore_mimic",
    "closing",
    "xacro_args",
}


_NONE = object()


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_)
    )


def number(value, where: str, unit: str = "") -> float:
    """One finite number (not a boolean, a string or a list), as ``float``."""
    if not _is_number(value) or not math.isfinite(float(value)):
        what = f"a number{f' [{unit}]' if unit else ''}"
        got = f"a list {value!r}" if isinstance(value, (list, tuple)) else repr(value)
        raise ModelFileError(f"{where} must be {what}, got {got} ({type(value).__name__})")
    return float(value)


def string(value, where: str, example: str = "...") -> str:
    """A string."""
    if not isinstance(value, str):
        raise ModelFileError(
            f'{where} must be a string ({where.rsplit(" ", 1)[-1]} = "{example}"), got '
            f"{value!r} ({type(value).__name__})"
        )
    return value


def strings(value, where: str, *, single: bool = False) -> tuple[str, ...]:
    """A list of strings; with ``single``, one string is a list of one (never its
    letters)."""
    if single and isinstance(value, str):
        return (value,)
    if not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value):
        one = " or a single string" if single else ""
        raise ModelFileError(
            f'{where} must be a list of strings (["a", "b"]){one}, got {value!r} '
            f"({type(value).__name__})"
        )
    return tuple(value)


def known_keys(tab: Mapping, allowed, name: str, where: str) -> None:
    """Refuse a key of table ``[name]`` that is not in ``allowed``."""
    bad = sorted(set(tab) - set(allowed))
    if bad:
        raise ModelFileError(
            f"{where}: unknown key(s) {', '.join(bad)} in [{name}]; keys: "
            + ", ".join(sorted(allowed))
        )


def floats(value, where: str, size: int | None = None) -> tuple[float, ...]:
    """A number or flat list of finite numbers, as a tuple (1 or ``size`` values).

    Booleans and strings are refused, not converted (``true`` is not ``1.0``)."""
    flat = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
    bad = next((x for x in flat if not _is_number(x)), _NONE)
    if bad is not _NONE:
        culprit = "" if bad is value else f" ({bad!r} is not a number)"
        raise ModelFileError(
            f"{where} must be a number or a list of numbers, got {value!r}{culprit}"
        )
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ModelFileError(f"{where} must be a flat list of finite numbers, got {value!r}")
    if size is not None and len(arr) not in (1, size):
        raise ModelFileError(f"{where} must have 1 or {size} values, got {len(arr)}")
    return tuple(float(x) for x in arr)


def table(doc: Mapping, key: str, where: str) -> dict:
    """``doc[key]`` as a dict (``{}`` if absent)."""
    v = doc.get(key, {})
    if not isinstance(v, Mapping):
        raise ModelFileError(f"{where}: [{key}] must be a table, got {v!r}")
    return dict(v)


def tip(value, where: str):
    """A tip: a link name, or an ``(x, y, z)`` point [m]."""
    if isinstance(value, str):
        return value
    t = floats(value, where, 3)
    if len(t) != 3:
        raise ModelFileError(f"{where} must be a link name or [x, y, z] [m], got {value!r}")
    return t


def hand_tips(value, where: str):
    """``None``, one tip for every finger, or ``{finger: tip}``."""
    if value is None:
        return None
    if isinstance(value, Mapping):
        return {str(k): tip(v, f"{where}: [hand.tips] {k}") for k, v in value.items()}
    return tip(value, f"{where}: [hand] tips")


def _mass(link: str, v, where: str) -> float:
    ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    x = float(v) if ok else math.nan
    if not (math.isfinite(x) and x > 0):
        raise ModelFileError(f"{where}: [masses] {link} must be a mass > 0 [kg], got {v!r}")
    return x


def link_values(tab: Mapping, name: str, size: int | None, where: str) -> dict:
    """``{link: mass}`` (``size=None``) or ``{link: (size,) floats}`` of table ``name``."""
    if not isinstance(tab, Mapping):
        raise ModelFileError(f"{where}: [{name}] must be a table link = ..., got {tab!r}")
    out: dict[str, float | tuple[float, ...]] = {}
    for link, v in tab.items():
        if size is None:
            out[str(link)] = _mass(link, v, where)
            continue
        vals = floats(v, f"{where}: [{name}] {link}")
        if len(vals) != size:
            what = "[x, y, z] [m]" if size == 3 else "[ixx, iyy, izz, ixy, ixz, iyz] [kg m^2]"
            raise ModelFileError(f"{where}: [{name}] {link} must be {what}, got {v!r}")
        out[str(link)] = vals
    return out


def hand_inputs(inputs, where: str) -> dict[str, float]:
    if isinstance(inputs, (list, tuple)):
        bad = [j for j in inputs if not isinstance(j, str)]
        if bad:
            raise ModelFileError(
                f"{where}: [hand] inputs must be joint names, got {bad[0]!r}; or give a "
                "[hand.inputs] table joint = angle [rad]"
            )
        inputs = {j: 0.0 for j in inputs}
    if not isinstance(inputs, Mapping):
        raise ModelFileError(
            f"{where}: [hand] inputs must be a list of joints or a table joint = angle "
            f"[rad], got {inputs!r}"
        )
    return {str(j): floats(v, f"{where}: [hand.inputs] {j}", 1)[0] for j, v in inputs.items()}


def hand_phalanges(phal, where: str) -> dict[str, tuple[str, ...]]:
    if not isinstance(phal, Mapping):
        raise ModelFileError(
            f"{where}: [hand.phalanges] must be a table finger = [links], got {phal!r}"
        )
    out = {}
    for k, links in phal.items():
        ok = isinstance(links, (list, tuple)) and all(isinstance(x, str) for x in links)
        if not ok or not links:
            raise ModelFileError(
                f"{where}: [hand.phalanges] {k} must be a list of link names, base to tip, "
                f"got {links!r}"
            )
        out[str(k)] = tuple(links)
    return out


def as_roles(roles, where: str):
    """``[roles]`` as :class:`~handmodel.model.roles.CouplingRoles` (or ``None``)."""
    from ..model.roles import CouplingRoles

    if roles is None or isinstance(roles, CouplingRoles):
        return roles
    if not isinstance(roles, Mapping):
        raise ModelFileError(
            f"{where}: [roles] must be a table (keys rigid, synergy, rigid_rules, "
            f"synergy_patterns, synergy_joints, use_mimic), got {roles!r}"
        )
    try:
        return CouplingRoles.from_mapping(roles)
    except HandModelError as e:
        raise ModelFileError(f"{where}: [roles]: {e}") from e


def model_table(model: dict, where: str) -> dict:
    if "urdf" not in model:
        raise ModelFileError(f'{where}: [model] needs urdf = "path/to/finger.urdf"')
    known_keys(model, _MODEL_KEYS, "model", where)
    string(model["urdf"], f"{where}: [model] urdf", "path/to/finger.urdf")
    if "name" in model:
        string(model["name"], f"{where}: [model] name", "finger")
    for key in ("phalanges", "ignore_mimic"):
        if key in model:
            model[key] = strings(model[key], f"{where}: [model] {key}")
    if "package_dirs" in model:
        model["package_dirs"] = strings(
            model["package_dirs"], f"{where}: [model] package_dirs", single=True
        )
    return model


def contacts_table(contacts: dict, where: str) -> dict:
    for link, c in contacts.items():
        if not isinstance(c, Mapping) or set(c) != {"point", "direction"}:
            raise ModelFileError(
                f"{where}: [contacts.{link}] needs exactly point = [x, y, z] [m] and "
                "direction = [x, y, z] (link frame)"
            )
        contacts[link] = {
            "point": floats(c["point"], f"{where}: [contacts.{link}] point"),
            "direction": floats(c["direction"], f"{where}: [contacts.{link}] direction"),
        }
    return contacts


def coupling_table(coupling: dict, where: str) -> dict:
    for j, spec in coupling.items():
        ok = isinstance(spec, list) and 1 <= len(spec) <= 3 and isinstance(spec[0], str)
        if not ok or not all(_is_number(x) and math.isfinite(x) for x in spec[1:]):
            raise ModelFileError(
                f"{where}: [coupling] {j} must be [master, multiplier, offset], got {spec!r}"
            )
    return coupling
