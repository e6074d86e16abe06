"""The gripper rig with the object placed by the hand: a free body the fingers move.

:class:`PlacedObjectRig` is :class:`~handmodel.sim.mujoco.rig.GripperRig` with the
cylinder on a planar free joint in the flexion plane (slides along x and z, a hinge
about its own axis y: the paper's gripper is planar) instead of fixed in the world.
Before the grasp it rests under gravity on a support (a small pedestal under it that
touches only the object, frictionless), where :class:`Placement` puts it: off the
gripper's centre line, clear of the extended fingers. Nothing else holds it: the
closing fingers push it across the support and lift it off it, and the grasp puts it
where it ends. Once the fingers hold it (``Placement.release_time``, by default the end
of the tendon ramp) the support is withdrawn (its contacts switched off), and the
phalanges and the palm face (:data:`PALM_FACE`, which the fingers pull some objects
against) alone hold it until every joint, the object's three included, is slower than
``SimSettings.rest_speed``. At rest its contact forces then balance its weight: the sum
of the forces and of their moments about its axis vanish
(:meth:`PlacedGraspRecord.object_balance`, :meth:`PlacedGraspRecord.object_moment`).

Gravity is :data:`~handmodel.sim.mujoco.free_object.PALM_DOWN` (``+z`` in the palm
frame): the gripper grasps the object from above and the object hangs in the closed
fingers. With the palm up the phalanges' normals all push the object toward the palm
and it would lie on the palm face rather than in the fingers.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ...exceptions import ParameterError
from . import mjcf as _mjcf
from .free_object import PALM_DOWN
from .objects import OBJECTS, GraspObject, SimSettings, _mujoco, _positive, _require
from .record import GraspRecord
from .rig import GripperRig

__all__ = [
    "PLACED_SETTINGS",
    "PLACEMENTS",
    "PlacedGraspRecord",
    "PlacedObjectRig",
    "Placement",
    "placement",
    "run_placed_grasp",
]

#: The placed rig's default settings: :class:`SimSettings` with the palm down and 100
#: noslip iterations (with the many contacts of a compliant object, 10 leave friction
#: creeping at 1e-4 to 1e-3 rad/s).
PLACED_SETTINGS = SimSettings(gravity=PALM_DOWN, noslip_iterations=100)

#: Height of the palm face the object meets, palm frame [m]: 16 mm below the finger
#: bases (the fingers stand on mounts), 1 mm below the 60 mm cylinders as they rest.
PALM_FACE = -0.016

#: Half width along x of the palm's face the object meets [m] (wider than the gripper).
_PALM_HALF_WIDTH = 0.05

#: The object's three joints (slide x [m], slide z [m], hinge about y [rad]).
_JOINTS = ("object_x", "object_z", "object_angle")


@dataclass(frozen=True)
class Placement:
    """Where an object rests before the grasp, on what, and when that lets go.

    Attributes:
        mass: The object's mass [kg], > 0 (its centre of mass on its axis).
        start: (x, z) of its axis where it rests on its support before the grasp, palm
            frame [m].
        release_time: When the support is withdrawn [s]; ``None``: at the end of the
            tendon ramp (``SimSettings.ramp_time``).
        support_width: Width of the pedestal's top face along x [m] (the object rests on
            it at ``start`` plus one radius along gravity).
    """

    mass: float
    start: tuple[float, float]
    release_time: float | None = None
    support_width: float = 0.01

    def __post_init__(self) -> None:
        _require(
            _positive(self.mass), f"Placement.mass must be a number > 0 [kg], got {self.mass}"
        )
        s = np.asarray(self.start, float)
        _require(
            s.shape == (2,) and bool(np.all(np.isfinite(s))),
            f"Placement.start must be (x, z) [m], got {self.start}",
        )
        object.__setattr__(self, "start", (float(s[0]), float(s[1])))
        _require(
            self.release_time is None or _positive(self.release_time),
            f"Placement.release_time must be > 0 [s] or None, got {self.release_time}",
        )
        _require(
            _positive(self.support_width),
            f"Placement.support_width must be > 0 [m], got {self.support_width}",
        )


#: The paper's three objects as the grasp experiments place them: each rests on its
#: support a little to the right of the gripper's centre line, clear of the extended
#: fingers, and the closing fingers push it where it ends. The 60 mm cylinders rest at
#: the height of the proximal phalanges (axis 15 mm above the finger bases, 0.8 mm off
#: the centre line: they clear the extended fingers by 1.1 mm), the 30 mm one 5 mm above
#: them, 2 mm off the line (from the fixed rig's 35 mm the fingertips squeeze it out
#: toward the palm, to the left or the right depending on the ramp). Masses: 20 g for
#: the 30 mm cylinder, 100 g for the 60 mm ones (40 mm long).
PLACEMENTS: dict[str, Placement] = {
    "rigid30": Placement(0.02, (0.002, 0.005)),
    "rigid60": Placement(0.1, (0.0008, 0.015)),
    "soft60": Placement(0.1, (0.0008, 0.015)),
}


def placement(obj: str | GraspObject) -> Placement:
    """The :data:`PLACEMENTS` entry of a paper object (by name or instance name).

    Raises:
        ParameterError: No placement for that object; the message lists the known ones.
    """
    name = obj.name if isinstance(obj, GraspObject) else str(obj)
    try:
        return PLACEMENTS[name]
    except KeyError:
        raise ParameterError(
            f"no placement for object {name!r}; pass a Placement, or use one of "
            f"{', '.join(PLACEMENTS)}"
        ) from None


@dataclass(frozen=True)
class PlacedGraspRecord:
    """A grasp of an object placed by the hand: the gripper's record and the object's path.

    Attributes:
        record: The :class:`GraspRecord`; its ``object`` is the object with ``center``
            where the grasp put it (its axis at the last sample), so figures and
            comparisons see the object where it is.
        placement: Where it started and its mass.
        pose: (T, 3) the object's axis ``(x, z)`` [m] and its rotation about y [rad]
            (from the start) at each recorded sample, palm frame.
        support_force: (T, 3) the support's force on the object [N] (zero once the
            fingers lift it, and after the release).
        palm_force: (T, 3) the palm's force on the object [N] (zero unless the fingers
            press it against the palm).
        world_moment: (T, 3) the moment of the support's and the palm's forces and of
            the object's weight about its axis point [N m] (the weight's is zero unless
            the centre of mass leaves the axis, as a deformed object's does).
        release_time: When the support was withdrawn [s].
    """

    record: GraspRecord
    placement: Placement
    pose: np.ndarray
    support_force: np.ndarray
    palm_force: np.ndarray
    world_moment: np.ndarray
    release_time: float

    @property
    def mass(self) -> float:
        """[kg]"""
        return self.placement.mass

    @property
    def start(self) -> np.ndarray:
        """(2,) its axis ``(x, z)`` before the grasp [m]."""
        return np.asarray(self.placement.start, float)

    @property
    def displacement(self) -> np.ndarray:
        """(2,) how far the hand moved its axis, ``(x, z)`` at the end minus the start [m]."""
        return self.pose[-1, :2] - self.start

    @property
    def weight(self) -> np.ndarray:
        """(3,) ``m g`` [N], palm frame."""
        return self.mass * np.asarray(self.record.settings.gravity)

    def object_balance(self, sample: int = -1) -> np.ndarray:
        """(3,) every contact force on the object (the phalanges', the palm's and the
        support's) plus its weight [N].

        Zero in x and z at rest (y is carried by the planar joint). Forces between the
        two fingers cancel in the sum.
        """
        rest = self.support_force[sample] + self.palm_force[sample]
        return self.record.force[sample].sum(axis=(0, 1)) + rest + self.weight

    def object_moment(self, sample: int = -1) -> np.ndarray:
        """(3,) moment of every contact force on the object (the phalanges', the palm's
        and the support's) about its axis point ``(x, 0, z)`` [N m]; its y part vanishes
        at rest (the free hinge; x and z are carried by the planar joint)."""
        rec = self.record
        c = np.array([self.pose[sample, 0], 0.0, self.pose[sample, 1]])
        F, P, M = rec.force[sample], rec.point[sample], rec.moment[sample]
        on = np.any(F != 0, axis=-1)
        fingers = np.cross(P[on] - c, F[on]).sum(axis=0) + M[on].sum(axis=0)
        return fingers + self.world_moment[sample]


class PlacedObjectRig(GripperRig):
    """The gripper rig with the object free in the flexion plane, placed by the fingers.

    Args:
        obj: The object (name or :class:`GraspObject`).
        place: Where it rests before the grasp (default: :func:`placement` of ``obj``).
        settings: As :class:`GripperRig` (default :data:`PLACED_SETTINGS`, palm down).
        params, urdf_path: As :class:`GripperRig`.

    Raises:
        ParameterError: ``obj`` is ``None``, has no default placement, or gravity is zero
            (nothing would rest on the support).
    """

    def __init__(
        self,
        obj: str | GraspObject,
        place: Placement | None = None,
        settings: SimSettings | None = None,
        **kwargs,
    ) -> None:
        if obj is None:
            raise ParameterError("PlacedObjectRig needs an object (a name or a GraspObject)")
        base = obj if isinstance(obj, GraspObject) else OBJECTS.get(str(obj), obj)
        self.placement = place if place is not None else placement(base)
        settings = settings or PLACED_SETTINGS
        if not np.any(settings.gravity):
            raise ParameterError(
                "PlacedObjectRig needs gravity (the object rests on its support under its "
                "weight); set SimSettings.gravity, e.g. PALM_DOWN"
            )
        super().__init__(obj, settings, **kwargs)
        self._support = self._id("GEOM", "object_support")
        self._support_bits = (
            int(self.model.geom_contype[self._support]),
            int(self.model.geom_conaffinity[self._support]),
        )
        self._dofs = np.array([self.model.jnt_dofadr[self._id("JOINT", j)] for j in _JOINTS])
        self._qpos = np.array([self.model.jnt_qposadr[self._id("JOINT", j)] for j in _JOINTS])
        self._poses: list[np.ndarray] = []
        self._palm = self._id("GEOM", "object_palm")
        self._object_body = self._id("BODY", "object_body")
        m = self.model
        inside = {self._object_body}
        for b in range(m.nbody):  # parents come before their children
            if m.body_parentid[b] in inside:
                inside.add(b)
        self._object_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in inside}
        self._world: list[np.ndarray] = []

    # ------------------------------------------------------------------ MJCF
    def _mjcf(self) -> str:
        root = ET.fromstring(super()._mjcf())
        world = root.find("worldbody")
        geom = None if world is None else world.find("geom[@name='object']")
        o, p = self.object, self.placement
        if world is None or geom is None or o is None:
            raise ParameterError("the rig's MJCF has no object geom to set free")
        world.remove(geom)
        x0, z0 = p.start
        body = ET.SubElement(world, "body", name="object_body", pos=_mjcf._fmt([x0, 0.0, z0]))
        for name, kind, axis in zip(
            _JOINTS, ("slide", "slide", "hinge"), ("1 0 0", "0 0 1", "0 1 0")
        ):
            ET.SubElement(body, "joint", name=name, type=kind, axis=axis, pos="0 0 0")
        del geom.attrib["pos"]
        geom.set("mass", repr(p.mass))
        geom.set("conaffinity", "9")  # the fingers (1) and the support (8)
        body.append(geom)
        # the pedestal: its top face one radius from the axis along gravity, square to it
        down = np.asarray(self.settings.gravity, float)
        down = down / np.linalg.norm(down)
        half = 0.002  # [m] half thickness
        centre = np.array([x0, 0.0, z0]) + (o.extent(down[[0, 2]]) + half) * down
        ET.SubElement(
            world,
            "geom",
            name="object_support",
            type="box",
            size=_mjcf._fmt([p.support_width / 2, o.length / 2, half]),
            pos=_mjcf._fmt(centre),
            zaxis=_mjcf._fmt(down),
            contype="8",
            conaffinity="0",
            condim="1",  # frictionless: the fingers slide the object across it
            priority="2",
            solref="0.002 1",
            solimp="0.99 0.999 0.001",
            rgba="0.4 0.4 0.4 0.5",
        )
        # the palm's face at PALM_FACE, which the object cannot pass (the fingers touch
        # no part of the palm, as in the fixed rig)
        ET.SubElement(
            world,
            "geom",
            name="object_palm",
            type="box",
            size=_mjcf._fmt([_PALM_HALF_WIDTH, o.length / 2 + 0.01, 0.005]),
            pos=_mjcf._fmt([0.0, 0.0, PALM_FACE - 0.005]),
            contype="8",
            conaffinity="0",
            rgba="0.5 0.5 0.5 0.3",
        )
        return _mjcf.to_string(root)

    # ------------------------------------------------------------------ run
    def _release_time(self) -> float:
        p = self.placement
        return self.settings.ramp_time if p.release_time is None else p.release_time

    def _apply_ligaments(self) -> None:
        """The ligaments (as the rig), and the support's withdrawal at the release time
        (called before every step)."""
        super()._apply_ligaments()
        m = self.model
        if m.geom_contype[self._support] and self.data.time >= self._release_time():
            m.geom_contype[self._support] = 0
            m.geom_conaffinity[self._support] = 0

    def _record(self, rows: dict[str, list]) -> None:
        super()._record(rows)  # after mj_forward: contacts consistent with the state
        self._poses.append(self.data.qpos[self._qpos].copy())
        w = self._world_wrenches()
        d = self.data
        arm = d.subtree_com[self._object_body] - d.xpos[self._object_body]
        w[1, 1] += np.cross(arm, self.placement.mass * np.asarray(self.settings.gravity))
        self._world.append(w)

    def _world_wrenches(self) -> np.ndarray:
        """(2, 2, 3) the support's and the palm's force on the object [N] and its moment
        about the object's axis point [N m], now."""
        mujoco = _mujoco()
        m, d = self.model, self.data
        centre = d.xpos[self._object_body]
        out, total = np.zeros(6), np.zeros((2, 2, 3))
        for i in range(d.ncon):
            c = d.contact[i]
            pair = (int(c.geom1), int(c.geom2))
            for k, g in enumerate((self._support, self._palm)):
                if g in pair and (pair[0] in self._object_geoms or pair[1] in self._object_geoms):
                    mujoco.mj_contactForce(m, d, i, out)
                    by_geom1 = np.asarray(c.frame).reshape(3, 3).T @ out[:3]
                    f = by_geom1 if pair[0] == g else -by_geom1
                    total[k, 0] += f
                    total[k, 1] += np.cross(np.asarray(c.pos) - centre, f)
        return total

    def run(self, progress=None) -> PlacedGraspRecord:  # type: ignore[override]
        """Rest the object on its support, close the fingers, withdraw the support, hold
        until everything is at rest, and record.

        Returns:
            The :class:`PlacedGraspRecord`.
        """
        m = self.model
        m.geom_contype[self._support], m.geom_conaffinity[self._support] = self._support_bits
        self._poses, self._world = [], []
        record = super().run(progress)
        pose = np.array(self._poses)
        pose[:, :2] += np.asarray(self.placement.start)
        end = (float(pose[-1, 0]), float(pose[-1, 1]))
        if self.object is None:  # set in __init__: this rig always holds an object
            raise ParameterError(
                "a placed-object rig needs an object: pass one of the names in OBJECTS"
            )
        record = dataclasses.replace(record, object=dataclasses.replace(self.object, center=end))
        world = np.array(self._world)
        return PlacedGraspRecord(
            record,
            self.placement,
            pose,
            world[:, 0, 0],
            world[:, 1, 0],
            world[:, 0, 1] + world[:, 1, 1],
            self._release_time(),
        )


def run_placed_grasp(
    obj: str | GraspObject,
    settings: SimSettings | None = None,
    place: Placement | None = None,
    **kwargs,
) -> PlacedGraspRecord:
    """Simulate one grasp of an object placed by the hand (see :class:`PlacedObjectRig`).

    Raises:
        OptionalDependencyError: MuJoCo is not installed.
    """
    return PlacedObjectRig(obj, place, settings, **kwargs).run()
