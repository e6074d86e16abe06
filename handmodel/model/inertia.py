"""Link inertias edited in a loaded URDF: new masses, centres of mass and tensors.

For description files whose masses are not physical (hand-scaled by their authors):
:func:`with_inertias` rewrites the ``<inertial>`` blocks of the named links and rebuilds
the Pinocchio model, leaving everything else of the description as it was. Masses are in
[kg], centres of mass in the link frame [m], inertia tensors about the centre of mass
[kg m^2].
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from ..description import urdf as _urdf
from ..exceptions import ParameterError, UnknownNameError

#: The six independent entries of an inertia tensor, in URDF attribute order.
TENSOR_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def with_inertias(
    robot: _urdf.RobotDescription,
    masses: Mapping[str, float],
    *,
    com: Mapping[str, Sequence[float]] | None = None,
    inertia: Mapping[str, Sequence[float]] | None = None,
) -> _urdf.RobotDescription:
    """The same description with new link inertias.

    Args:
        robot: The loaded description.
        masses: ``{link: mass}`` [kg], > 0.
        com: ``{link: (x, y, z)}`` centre of mass in the link frame [m]; default:
            unchanged.
        inertia: ``{link: (ixx, iyy, izz, ixy, ixz, iyz)}`` about the centre of mass
            [kg m^2]; default: the file's tensor scaled by new mass / old mass (same
            shape, uniform density).

    Returns:
        A new :class:`~handmodel.description.urdf.RobotDescription` (new XML, new model).

    Raises:
        UnknownNameError: A link does not exist.
        ParameterError: A mass is not positive, a vector has the wrong size, the link
            has no inertia to scale and none is given, or the new model is invalid.
    """
    import pinocchio as pin
    from lxml import etree

    com, inertia = dict(com or {}), dict(inertia or {})
    root = etree.fromstring(robot.xml.encode())
    links = {e.get("name"): e for e in root.findall("link")}
    for link in {*masses, *com, *inertia}:
        if link not in links:
            raise UnknownNameError("link", link, links, "with_masses names links")
        if link not in masses:
            raise ParameterError(f"link {link!r}: give its mass too (masses={{...}}) [kg]")
    for link, mass in masses.items():
        _set_inertial(links[link], link, _mass(link, mass), com.get(link), inertia.get(link))
    xml = etree.tostring(root, encoding="unicode")
    try:
        model = pin.buildModelFromXML(xml)
    except Exception as e:  # Pinocchio raises RuntimeError with C++ text
        raise ParameterError(f"the new inertias do not give a valid model: {e}") from e
    return dataclasses.replace(robot, model=model, xml=xml)


def _mass(link: str, mass) -> float:
    mass = float(mass)
    if not (np.isfinite(mass) and mass > 0):
        raise ParameterError(f"link {link!r}: mass must be > 0 [kg], got {mass}")
    return mass


def _old_inertial(inert) -> tuple[float, list[float] | None]:
    """Mass [kg] and tensor [kg m^2] an ``<inertial>`` element states."""
    if inert is None:
        return 0.0, None
    me = inert.find("mass")
    old_mass = float(me.get("value")) if me is not None else 0.0
    te = inert.find("inertia")
    old_tensor = None if te is None else [float(te.get(k, 0.0)) for k in TENSOR_KEYS]
    return old_mass, old_tensor


def _tensor(link: str, mass: float, given, old_mass: float, old_tensor) -> list[float]:
    """The new tensor: the one given, else the old one scaled to the new mass."""
    if given is not None:
        tensor = [float(v) for v in given]
        if len(tensor) != 6 or not np.all(np.isfinite(tensor)):
            raise ParameterError(
                f"link {link!r}: inertia must be 6 numbers (ixx, iyy, izz, ixy, ixz, "
                f"iyz) [kg m^2], got {given!r}"
            )
        return tensor
    if old_tensor is not None and old_mass > 0:
        return [v * mass / old_mass for v in old_tensor]
    raise ParameterError(
        f"link {link!r} has no inertia to scale; give inertia={{{link!r}: (ixx, "
        "iyy, izz, ixy, ixz, iyz)}} [kg m^2]"
    )


def _com(link: str, value) -> np.ndarray:
    c = np.asarray(value, float).reshape(-1)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ParameterError(f"link {link!r}: com must be 3 numbers [m]")
    return c


def _set_inertial(el, link: str, mass: float, com, inertia) -> None:
    """Rewrite the ``<inertial>`` block of link element ``el`` in place."""
    from lxml import etree

    inert = el.find("inertial")
    old_mass, old_tensor = _old_inertial(inert)
    if inert is None:
        inert = etree.SubElement(el, "inertial")
    tensor = _tensor(link, mass, inertia, old_mass, old_tensor)
    for child in list(inert):
        if child.tag in ("mass", "inertia") or (child.tag == "origin" and com is not None):
            inert.remove(child)
    if com is not None:
        c = _com(link, com)
        etree.SubElement(inert, "origin", xyz=" ".join(repr(float(v)) for v in c))
    etree.SubElement(inert, "mass", value=repr(mass))
    etree.SubElement(inert, "inertia", {k: repr(v) for k, v in zip(TENSOR_KEYS, tensor)})
