"""A compliant cylinder: a rigid core under a ring of pads on radial springs.

:class:`PadRingRig` is :class:`~handmodel.sim.mujoco.placed.PlacedObjectRig` (the object
free in the flexion plane, placed by the closing fingers) with the cylinder's surface
made of ``pads`` capsules (axes along y, the cylinder's axis) around a rigid core. Each
pad slides radially on its own joint with stiffness ``stiffness`` [N/m] and damping set
for critical damping of the pad's mass, ``2 sqrt(k m)`` [N s/m]; its travel is limited
to ``travel`` [m] either way (no preload: an unloaded pad hangs ``m g / k`` off its
place, 0.04 mm). A phalanx pressing on the
cylinder pushes the pads it touches in, so the surface deforms under the contact
(millimetres at the grasp's newtons) and the contact spreads over several pads: a
deformable body, coarse (one pad per ``360 / pads`` degrees), not a continuum.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ...exceptions import ParameterError
from . import mjcf as _mjcf
from .objects import GraspObject, SimSettings, _mujoco, _positive, _require, grasp_object
from .placed import PlacedObjectRig, Placement

__all__ = ["STIFF_CONTACT", "PadRing", "PadRingRig", "placed_rig"]

#: The contact law of the pads and the core: the rigid cylinders' stiff contact (the
#: compliance is the pads' springs, not the contact).
STIFF_CONTACT: dict[str, str] = {"solref": "0.002 1", "solimp": "0.99 0.999 0.001"}


@dataclass(frozen=True)
class PadRing:
    """The compliant surface of :class:`PadRingRig`.

    Attributes:
        pads: Number of pads around the cylinder (>= 8).
        stiffness: Radial stiffness of each pad [N/m].
        pad_mass: Mass of each pad [kg] (part of the object's mass).
        travel: Largest travel of a pad from its place, in or out [m].
    """

    pads: int = 16
    stiffness: float = 500.0
    pad_mass: float = 0.002
    travel: float = 0.004

    def __post_init__(self) -> None:
        _require(
            isinstance(self.pads, int) and self.pads >= 8,
            f"PadRing.pads must be an integer >= 8, got {self.pads!r}",
        )
        for name in ("stiffness", "pad_mass", "travel"):
            v = getattr(self, name)
            _require(_positive(v), f"PadRing.{name} must be > 0, got {v}")

    @property
    def damping(self) -> float:
        """Critical damping of one pad on its spring, ``2 sqrt(k m)`` [N s/m]."""
        return 2.0 * math.sqrt(self.stiffness * self.pad_mass)


class PadRingRig(PlacedObjectRig):
    """:class:`PlacedObjectRig` with a compliant cylinder (see the module).

    Args:
        obj, place, settings: As :class:`PlacedObjectRig`.
        ring: The pads (default :class:`PadRing`).
        **kwargs: As :class:`PlacedObjectRig`.

    Raises:
        ParameterError: The pads do not fit (their mass exceeds the object's, or the
            core would vanish).
    """

    def __init__(self, obj, place=None, settings=None, ring: PadRing | None = None, **kwargs):
        self.ring = ring or PadRing()
        super().__init__(obj, place, settings, **kwargs)
        n = self.ring.pads
        self._pad_joints = [self._id("JOINT", f"object_pad{k}_slide") for k in range(n)]
        self._pad_geoms = [self._id("GEOM", f"object_pad{k}_geom") for k in range(n)]

    def _mjcf(self) -> str:
        root = ET.fromstring(super()._mjcf())
        body = root.find(".//body[@name='object_body']")
        geom = None if body is None else body.find("geom[@name='object']")
        o, p, ring = self.object, self.placement, self.ring
        if body is None or geom is None or o is None:
            raise ParameterError("the placed rig's MJCF has no object body")
        if o.shape != "cylinder":
            raise ParameterError(
                f"the pad ring makes a compliant cylinder; object {o.name!r} is a {o.shape}"
            )
        n = ring.pads
        radius = o.extent((1.0, 0.0))  # the cylinder's radius
        rp = radius * math.sin(math.pi / n) * 1.05  # neighbours overlap a little
        core = radius - 2 * rp - ring.travel
        if core <= 0 or n * ring.pad_mass >= p.mass:
            raise ParameterError(
                f"{n} pads of {ring.pad_mass} kg, radius {rp:.4f} m and travel "
                f"{ring.travel} m do not fit a cylinder of radius {radius} m and mass "
                f"{p.mass} kg; use more pads, a smaller travel or lighter pads"
            )
        geom.set("size", _mjcf._fmt([core, o.length / 2]))
        geom.set("mass", repr(p.mass - n * ring.pad_mass))
        half = o.length / 2 - rp
        for k in range(n):
            a = 2 * math.pi * k / n
            u = np.array([math.cos(a), 0.0, math.sin(a)])
            pad = ET.SubElement(
                body, "body", name=f"object_pad{k}", pos=_mjcf._fmt((radius - rp) * u)
            )
            ET.SubElement(
                pad,
                "joint",
                name=f"object_pad{k}_slide",
                type="slide",
                axis=_mjcf._fmt(u),
                range=_mjcf._fmt([-ring.travel, ring.travel]),
                stiffness=repr(ring.stiffness),
                damping=repr(ring.damping),
            )
            attrs: dict[str, str] = {
                "name": f"object_pad{k}_geom",
                "type": "capsule",
                "size": repr(rp),
                "fromto": _mjcf._fmt([0.0, -half, 0.0, 0.0, half, 0.0]),
                "mass": repr(ring.pad_mass),
                "rgba": "0.9 0.65 0.35 0.8",
            }
            for key in ("contype", "conaffinity", "condim", "priority", "friction"):
                value = geom.get(key)
                if value is not None:
                    attrs[key] = value
            attrs.update(STIFF_CONTACT)
            ET.SubElement(pad, "geom", attrs)
        for key, v in STIFF_CONTACT.items():
            geom.set(key, v)
        return _mjcf.to_string(root)

    def pad_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pads now: travel along their outward radius [m] (<= 0: pushed in),
        outward unit radius in the palm frame (3,) each, and the total contact force
        on each pad from outside the object [N].

        Returns:
            (pads,) travel, (pads, 3) radii, (pads, 3) forces.
        """
        mujoco = _mujoco()
        m, d, n = self.model, self.data, self.ring.pads
        travel = np.array([d.qpos[m.jnt_qposadr[j]] for j in self._pad_joints])
        radii = np.array([d.xaxis[j] for j in self._pad_joints])
        force = np.zeros((n, 3))
        out = np.zeros(6)
        slot = {g: k for k, g in enumerate(self._pad_geoms)}
        for i in range(d.ncon):
            c = d.contact[i]
            for g, sign in ((int(c.geom1), -1.0), (int(c.geom2), 1.0)):
                if g in slot:
                    mujoco.mj_contactForce(m, d, i, out)
                    force[slot[g]] += sign * (np.asarray(c.frame).reshape(3, 3).T @ out[:3])
        return travel, radii, force


def placed_rig(
    obj: str | GraspObject,
    settings: SimSettings | None = None,
    place: Placement | None = None,
    **kwargs,
) -> PlacedObjectRig:
    """The placed rig of an object as the grasp experiments run it: a
    :class:`PadRingRig` (default :class:`PadRing`) for a ``soft`` object, a
    :class:`PlacedObjectRig` for a rigid one.

    Raises:
        ParameterError: As the rigs.
    """
    o = grasp_object(obj)
    if o.soft:
        return PadRingRig(o, place, settings, **kwargs)
    return PlacedObjectRig(o, place, settings, **kwargs)
