"""The gripper rig with a free object: its weight borne by the fingers.

:class:`FreeObjectRig` is :class:`~handmodel.sim.mujoco.rig.GripperRig` with the
cylinder on a MuJoCo free joint (a body of mass ``mass`` [kg], its centre of mass on its
axis) instead of fixed in the world. During the tendon ramp a weld equality holds it in
place (the experimenter's hand, or the mount); at the end of the ramp
(``SimSettings.ramp_time``) the weld is released and the object hangs in the fingers
under gravity until the grasp is at rest (every joint speed, the free joint's included,
below ``SimSettings.rest_speed``). Nothing else holds it: at rest the contact forces of
the phalanges alone balance its weight, which is what
:mod:`handmodel.estimation.object_balance` assumes.

With the default rig gravity ``(0, 0, -9.81)`` (fingers pointing up) the phalanges'
normals push the object toward the palm and only friction could hold it;
:data:`PALM_DOWN` turns the gripper over (gravity ``+z`` in the palm frame), so that the
object hangs in the closed fingers.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ...exceptions import ParameterError
from . import mjcf as _mjcf
from .objects import GraspObject, SimSettings, _mujoco
from .record import GraspRecord
from .rig import GripperRig

__all__ = ["PALM_DOWN", "FreeGraspRecord", "FreeObjectRig", "run_free_grasp"]

#: Gravity in the palm frame with the palm facing down and the fingers hanging [m/s^2].
PALM_DOWN = (0.0, 0.0, 9.81)


@dataclass(frozen=True)
class FreeGraspRecord:
    """A free-object grasp: the gripper's record and the object's final state.

    Attributes:
        record: The :class:`GraspRecord` (true contact forces per phalanx).
        mass: The object's mass [kg].
        center: (3,) its centre of mass at the last sample, palm frame [m].
        start: (3,) its centre when released [m].
        speed: Its final linear speed [m/s].
    """

    record: GraspRecord
    mass: float
    center: np.ndarray
    start: np.ndarray
    speed: float

    @property
    def weight(self) -> np.ndarray:
        """(3,) ``m g`` [N], palm frame."""
        return self.mass * np.asarray(self.record.settings.gravity)

    def object_balance(self, sample: int = -1) -> np.ndarray:
        """(3,) the true contact forces on the object plus its weight [N]: zero at rest
        when the fingers alone hold it."""
        return self.record.force[sample].sum(axis=(0, 1)) + self.weight


class FreeObjectRig(GripperRig):
    """The gripper rig with the object on a free joint, released after the ramp.

    Args:
        obj: The object (name or :class:`GraspObject`).
        mass: Its mass [kg], > 0.
        settings: As :class:`GripperRig` (default: :data:`PALM_DOWN` gravity).
        params, urdf_path: As :class:`GripperRig`.

    Raises:
        ParameterError: ``obj`` is ``None`` or ``mass`` is not a finite number > 0.
    """

    def __init__(self, obj, mass: float, settings: SimSettings | None = None, **kwargs) -> None:
        if obj is None:
            raise ParameterError("FreeObjectRig needs an object (a name or a GraspObject)")
        if not (isinstance(mass, (int, float)) and np.isfinite(mass) and mass > 0):
            raise ParameterError(f"mass must be a finite number > 0 [kg], got {mass!r}")
        self.mass = float(mass)
        super().__init__(obj, settings or SimSettings(gravity=PALM_DOWN), **kwargs)
        self._weld = self._id("EQUALITY", "object_hold")
        self._object_body = self._id("BODY", "object_body")
        self._start = None

    def _mjcf(self) -> str:
        root = ET.fromstring(super()._mjcf())
        world, equality = root.find("worldbody"), root.find("equality")
        geom = None if world is None else world.find("geom[@name='object']")
        o = self.object
        if world is None or equality is None or geom is None or o is None:
            raise ParameterError("the rig's MJCF has no object geom to set free")
        world.remove(geom)
        body = ET.SubElement(
            world, "body", name="object_body", pos=_mjcf._fmt([o.center[0], 0.0, o.center[1]])
        )
        ET.SubElement(body, "freejoint", name="object_free")
        del geom.attrib["pos"]
        geom.set("mass", repr(self.mass))
        body.append(geom)
        ET.SubElement(equality, "weld", name="object_hold", body1="object_body")
        return _mjcf.to_string(root)

    def _apply_ligaments(self) -> None:
        """The ligaments (as the rig), and the release of the object's weld at the end
        of the ramp (called before every step)."""
        super()._apply_ligaments()
        d = self.data
        if d.eq_active[self._weld] and d.time >= self.settings.ramp_time:
            self._start = d.xipos[self._object_body].copy()
            d.eq_active[self._weld] = 0

    def run(self, progress=None) -> FreeGraspRecord:  # type: ignore[override]
        """Ramp with the object held, release it, hold until at rest, and record.

        Returns:
            The :class:`FreeGraspRecord`.
        """
        mujoco = _mujoco()
        self.data.eq_active[self._weld] = 1
        self._start = None
        record = super().run(progress)
        mujoco.mj_forward(self.model, self.data)
        center = self.data.xipos[self._object_body].copy()
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._object_body, vel, 0
        )
        start = center if self._start is None else self._start
        return FreeGraspRecord(record, self.mass, center, start, float(np.linalg.norm(vel[3:])))


def run_free_grasp(
    obj: str | GraspObject, mass: float, settings: SimSettings | None = None, **kwargs
) -> FreeGraspRecord:
    """Simulate one free-object grasp (see :class:`FreeObjectRig`).

    Raises:
        OptionalDependencyError: MuJoCo is not installed.
    """
    return FreeObjectRig(obj, mass, settings, **kwargs).run()
