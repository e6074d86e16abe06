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


def floats(value, where: str, size: int | None = None) -> tuple[float, ...]:
    """A number or flat list of finite numbers, as a tuple (1 or ``size`` values)."""
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ModelFileError(
            f"{where} must be a number or a list of numbers, got {value!r}"
        ) from None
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
    out = {}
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
    bad = set(model) - _MODEL_KEYS
    if bad:
        raise ModelFileError(
            f"{where}: unknown key(s) {', '.join(sorted(bad))} in [model]; keys: "
            + ", ".join(sorted(_MODEL_KEYS))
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
        if not ok:
            raise ModelFileError(
                f"{where}: [coupling] {j} must be [master, multiplier, offset], got {spec!r}"
            )
    return coupling
