"""The paper's grasp experiments (Sec. VII.C, Fig. 10-11) rebuilt in MuJoCo.

The rig is a two-finger gripper (:mod:`handmodel.designs.gripper`) of pin or rolling
joints: by default the SoftHand gripper (``urdf/softhand_gripper.urdf``), or e.g.
:func:`~handmodel.designs.gripper.openhand_gripper_urdf`, converted to MJCF from the
URDF the estimator loads (:mod:`handmodel.sim.mujoco.mjcf`), plus what a URDF cannot say:

* **Joints**: coordinate ``i`` drives ``k`` joints, ``k = 1`` for a pin joint, 2 for a
  rolling joint, whose ``<mimic>`` becomes a MuJoCo joint equality (halves equal); its
  value is their mean (a half angle, or a pin joint's angle).
* **Tendon**: one fixed tendon over the joints of both fingers, coefficient ``r_i / k``
  on each joint of coordinate ``i`` (``r`` from :class:`~handmodel.SoftHandParameters`
  or a design's :class:`~handmodel.sim.grippers.Actuation`), driven by one motor whose
  force is the tendon force ``f`` [N] (read back, ``actuator_force``): the generalised
  force on each coordinate is exactly ``r_i f``.
* **Elastic field**: before every step, ``-E_i(h) / k`` [N m] goes to ``qfrc_applied``
  of each joint of coordinate ``i``, ``E`` the library's own field (``params.ligament()``:
  the :class:`~handmodel.SoftHandLigament`, or a model file's ``linear_spring``) at the
  coordinates ``h``: together ``-E_i``, the field's generalised force.
* **Gravity** ``(0, 0, -9.81)`` m/s^2 in the palm frame (the fingers point up), joint
  damping and armature to make the ramp quasi-static (neither acts at rest).
* **Contacts**: the phalanges touch the object and the other finger's phalanges, never
  their own finger, the palm or the finger bases.
* **Objects** (:class:`~handmodel.sim.mujoco.objects.GraspObject`: cylinders, boxes,
  spheres): cylinders with their axis normal to the flexion plane, fixed in the world
  (held by the experimenter's mount), all grasped by the same gripper (finger spacing
  :data:`~handmodel.sim.mujoco.objects.GRASP_SPACING`), clear of the extended fingers:
  the closing fingers come to them. 30 mm and 60 mm rigid (stiff contact,
  ``solref = (0.002, 1)``, ``solimp = (0.99, 0.999, 0.001)``: hundredths of a millimetre
  of penetration), 60 mm soft (MuJoCo soft contact, ``solref = (0.02, 1)``,
  ``solimp = (0.9, 0.95, 0.01)``: millimetres; a compliant contact law on a rigid
  cylinder, not a deformable body). Friction coefficient 1 (the paper covers
  its objects with neoprene), elliptic friction cones, and MuJoCo's noslip solver
  (``SimSettings.noslip_iterations``) so that friction holds instead of creeping. The
  object's geom has priority, so its friction, ``solref`` and ``solimp`` are those of its
  contacts (MuJoCo would otherwise mix them with the phalanges' defaults).

The motor force ramps smoothly from 0 to its final value, then holds until the gripper
is at rest (largest joint speed below ``SimSettings.rest_speed``, 1e-6 rad/s): the last
sample is a static equilibrium. At every recorded instant the record holds the half
angles, the tendon force and the TRUE contact force on every phalanx: the sum of
MuJoCo's contact forces (``mj_contactForce``) on that phalanx, as the force the phalanx
exerts on what it touches (the library's sign), its point of application and the
residual moment when a phalanx has several contacts.

The estimator then sees only the posture, the tendon force and gravity, as on the real
gripper. Its output (a normal force per phalanx, at the midpoint) is compared with the
true force projected on the phalanx's palmar normal (what the paper's normal force
sensors measure); the tangential part and the off-midpoint contact points are what
hypotheses H1* and H2* ignore.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ...description import urdf
from ...designs import softhand
from ...exceptions import ParameterError, ViewerError
from ...model.finger import Finger
from ..grippers import Actuation
from . import mjcf as _mjcf
from .objects import GRIPPER_URDF, SIDES, GraspObject, SimSettings, _mujoco, grasp_object
from .record import GraspRecord, gripper_fingers


# ---------------------------------------------------------------------- the rig
class GripperRig:
    """A two-finger gripper in MuJoCo (the SoftHand's by default), built from its URDF.

    Args:
        obj: The object (name or :class:`GraspObject`), or ``None`` for the free closure.
        settings: Integration and loading.
        params: Elastic field and tendon moment arms: anything with ``r`` [m] and
            ``ligament()`` (the field); default :data:`handmodel.designs.softhand.DEFAULTS`,
            or a design's :class:`~handmodel.sim.grippers.Actuation`.
        urdf_path: The gripper URDF. Default: the object's ``spacing`` given to
            :func:`~handmodel.designs.softhand.gripper_urdf`, else the bundled
            ``urdf/softhand_gripper.urdf``.

    Attributes:
        robot: The loaded URDF.
        fingers: ``{side: Finger}``, each with the palm as base frame.
        xml: The MJCF text.
        model, data: MuJoCo's.

    Raises:
        OptionalDependencyError: MuJoCo is not installed (``pip install 'handmodel[sim]'``).
        URDFError: The URDF cannot be loaded or converted.
        ParameterError: Parameters whose sizes do not match the fingers.
    """

    def __init__(
        self,
        obj: str | GraspObject | None = None,
        settings: SimSettings | None = None,
        params: softhand.SoftHandParameters | Actuation | None = None,
        urdf_path: str | Path | None = None,
    ) -> None:
        mujoco = _mujoco()
        self.object = None if obj is None else grasp_object(obj)
        self.settings = settings or SimSettings()
        self.params = params or softhand.DEFAULTS
        if urdf_path is not None:
            self.robot = urdf.load(urdf_path)
            self.urdf_text = Path(urdf_path).read_text()
        elif self.object is not None and self.object.spacing is not None:
            self.urdf_text = softhand.gripper_urdf(spacing=self.object.spacing)
            self.robot = urdf.load(self.urdf_text, from_string=True)
        else:
            self.robot = urdf.load(GRIPPER_URDF)
            self.urdf_text = GRIPPER_URDF.read_text()
        self.fingers = gripper_fingers(self.robot)
        self.ligament = self.params.ligament()
        self.r = np.asarray(self.params.r, float)
        n = self.fingers[SIDES[0]].n
        if len(self.r) != n or self.ligament.size not in (1, n):
            raise ParameterError(
                f"the parameters are for {len(self.r)} coordinates, the fingers have {n}"
            )
        self.xml = self._mjcf()
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as e:
            raise ParameterError(f"MuJoCo rejects the generated model: {e}") from e
        self.data = mujoco.MjData(self.model)
        self._index()

    # ------------------------------------------------------------------ MJCF
    def _mjcf(self) -> str:
        s = self.settings
        # Collision bits: the object (type 2, affinity 1) touches both fingers; the left
        # finger (type 1|4, affinity 2) and the right (type 1, affinity 2|4) touch each
        # other; no finger touches itself, the palm or the finger bases touch nothing.
        bits = {"left": ("5", "2"), "right": ("1", "6")}
        side_of = {lk: side for side, fg in self.fingers.items() for lk in fg.phalanges}

        def geom_attributes(link: str) -> dict[str, str]:
            if link in side_of:
                contype, conaffinity = bits[side_of[link]]
                return {
                    "contype": contype,
                    "conaffinity": conaffinity,
                    "condim": "3",
                    "rgba": "0.6 0.72 0.83 1",
                }
            return {"contype": "0", "conaffinity": "0"}

        body, equalities = _mjcf.body_tree(
            self.robot,
            geom_attributes=geom_attributes,
            joint_attributes={"damping": repr(s.damping), "armature": repr(s.armature)},
        )
        root = ET.Element("mujoco", model=f"{self.robot.urdf.robot.name}_rig")
        ET.SubElement(root, "compiler", angle="radian", autolimits="true")
        ET.SubElement(
            root,
            "option",
            timestep=repr(s.timestep),
            gravity=_mjcf._fmt(s.gravity),
            integrator="implicitfast",
            cone="elliptic",
            noslip_iterations=str(s.noslip_iterations),
            noslip_tolerance="1e-12",  # MuJoCo's 1e-6 leaves a creep of 3e-6 rad/s
        )
        world = ET.SubElement(root, "worldbody")
        # a camera looking along +y at the flexion plane, for offscreen images
        ET.SubElement(
            world, "camera", name="side", pos="0 -0.22 0.035", xyaxes="1 0 0 0 0 1", fovy="30"
        )
        ET.SubElement(world, "light", pos="0 -0.3 0.3", dir="0 1 -1", directional="true")
        world.append(body)
        if self.object is not None:
            o = self.object
            ET.SubElement(
                world,
                "geom",
                _mjcf.object_geometry(o),
                name="object",
                pos=_mjcf._fmt([o.center[0], 0.0, o.center[1]]),
                contype="2",
                conaffinity="1",
                condim="3" if o.friction > 0 else "1",
                priority="1",  # its friction, solref and solimp rule its contacts
                friction=_mjcf._fmt([o.friction, 0.005, 0.0001]),
                solref=_mjcf._fmt(o.solref),
                solimp=_mjcf._fmt(o.solimp),
                rgba="0.9 0.65 0.35 0.6" if o.soft else "0.6 0.6 0.7 0.6",
            )
        eq = ET.SubElement(root, "equality")
        for e in equalities:
            e.set("solref", _mjcf._fmt(s.equality_solref))
            eq.append(e)
        tendon = ET.SubElement(ET.SubElement(root, "tendon"), "fixed", name="tendon")
        for side in SIDES:
            fg = self.fingers[side]
            for i, master in enumerate(fg.coordinate_names):
                halves = self._halves(fg, master)
                for joint in halves:
                    coef = float(self.r[i]) / len(halves)
                    ET.SubElement(tendon, "joint", joint=joint, coef=repr(coef))
        ET.SubElement(
            ET.SubElement(root, "actuator"), "motor", name="motor", tendon="tendon", gear="1"
        )
        return _mjcf.to_string(root)

    def render(self, width: int = 480, height: int = 360) -> np.ndarray:
        """An offscreen MuJoCo image of the current state from the side camera.

        Needs an offscreen OpenGL platform (EGL, else OSMesa); machines without one get
        the matplotlib drawing of :func:`plot_postures` instead.

        Returns:
            (height, width, 3) RGB image, uint8.

        Raises:
            ViewerError: No offscreen OpenGL platform could be created.
        """
        mujoco = _mujoco()
        m, d = self.model, self.data
        ctx, errors = None, []
        for backend in ("egl", "osmesa"):
            try:
                module = __import__(f"mujoco.{backend}", fromlist=["GLContext"])
                ctx = module.GLContext(width, height)
                ctx.make_current()
                break
            except Exception as e:  # missing library, no device: try the next
                errors.append(f"{backend}: {e}")
                ctx = None
        if ctx is None:
            raise ViewerError(
                "no offscreen OpenGL platform for MuJoCo (" + "; ".join(errors) + "); "
                "install EGL or OSMesa, or use plot_postures"
            )
        try:
            m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
            m.vis.global_.offheight = max(m.vis.global_.offheight, height)
            mujoco.mj_forward(m, d)
            scene = mujoco.MjvScene(m, maxgeom=1000)
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "side")
            con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
            viewport = mujoco.MjrRect(0, 0, width, height)
            mujoco.mjv_updateScene(
                m, d, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scene
            )
            mujoco.mjr_render(viewport, scene, con)
            rgb = np.zeros((height, width, 3), np.uint8)
            mujoco.mjr_readPixels(rgb, None, viewport, con)
            con.free()
        except Exception as e:  # a GL error inside MuJoCo
            raise ViewerError(f"MuJoCo offscreen rendering failed: {e}") from e
        finally:
            ctx.free()
        return np.flipud(rgb).copy()

    def _halves(self, fg: Finger, master: str) -> list[str]:
        """The URDF joints that a coordinate drives (master first, then its mimics)."""
        mimics = [m.joint for m in self.robot.mimics.values() if m.master == master]
        return [master, *mimics]

    def _index(self) -> None:
        """MuJoCo addresses of the halves, phalanx bodies, equalities and object."""
        m = self.model
        self.joint_names = tuple(m.joint(i).name for i in range(m.njnt))
        # per side: (n, 2) qpos addresses of the two halves, (n, 2) dof addresses
        self._qadr, self._dadr, self._body = {}, {}, {}
        for side in SIDES:
            fg = self.fingers[side]
            halves = np.array(
                [self._coordinate_joints(fg, master) for master in fg.coordinate_names]
            )
            self._qadr[side], self._dadr[side] = m.jnt_qposadr[halves], m.jnt_dofadr[halves]
            self._body[side] = np.array([self._id("BODY", lk) for lk in fg.phalanges])
        self._eq_pairs = self._equality_pairs()
        self._object_geom = self._id("GEOM", "object") if self.object else -1
        self._body_slot = {
            int(b): (s_i, j)
            for s_i, side in enumerate(SIDES)
            for j, b in enumerate(self._body[side])
        }

    def _equality_pairs(self) -> np.ndarray:
        """(E, 2) qpos addresses ``(mimic, master)`` of every ``<mimic>`` equality."""
        adr = self.model.jnt_qposadr
        return np.array(
            [
                [adr[self._id("JOINT", mm.joint)], adr[self._id("JOINT", mm.master)]]
                for mm in self.robot.mimics.values()
            ]
        )

    def _id(self, kind: str, name: str) -> int:
        """MuJoCo's id of a named ``BODY``, ``JOINT`` or ``GEOM``."""
        mujoco = _mujoco()
        return mujoco.mj_name2id(self.model, getattr(mujoco.mjtObj, f"mjOBJ_{kind}"), name)

    def _coordinate_joints(self, fg: Finger, master: str) -> list[int]:
        """Joint ids of the joints a coordinate drives (master first): one for a pin
        joint, two halves for a rolling joint.

        Raises:
            ParameterError: A ``<mimic>`` that is not an equal twin (multiplier 1, offset
                0), or coordinates of one finger driving different numbers of joints.
        """
        halves = self._halves(fg, master)
        for mm in self.robot.mimics.values():
            if mm.master == master and (mm.multiplier != 1 or mm.offset != 0):
                raise ParameterError(
                    f"joint {mm.joint!r} mimics {master!r} with multiplier {mm.multiplier} "
                    f"and offset {mm.offset}; the rig models pin joints and rolling joints "
                    "(equal halves, multiplier 1, offset 0) only"
                )
        first = self._halves(fg, fg.coordinate_names[0])
        if len(halves) != len(first):
            raise ParameterError(
                f"coordinate {master!r} drives {len(halves)} joints and "
                f"{fg.coordinate_names[0]!r} {len(first)}; the rig needs every joint of a "
                "finger of one kind (all pin joints, or all rolling joints)"
            )
        return [self._id("JOINT", j) for j in halves]

    # ------------------------------------------------------------------ state
    def half_angles(self) -> np.ndarray:
        """(2, n) current coordinates [rad]: the mean of each rolling joint's halves (its
        half angle), or a pin joint's angle."""
        qpos = self.data.qpos
        return np.stack([qpos[self._qadr[s]].mean(axis=1) for s in SIDES])

    def _apply_ligaments(self) -> None:
        h = self.half_angles()
        E = self.ligament.torque(h)  # (2, n) [N m] on each coordinate
        qfrc = self.data.qfrc_applied
        for s_i, side in enumerate(SIDES):
            adr = self._dadr[side]  # (n, k): each of the k joints takes E / k
            for c in range(adr.shape[1]):
                qfrc[adr[:, c]] = -E[s_i] / adr.shape[1]

    def contact_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """The contacts on every phalanx at the current state (with the object, or with
        the other finger's phalanges).

        Returns:
            force (2, m, 3) each phalanx exerts on what it touches [N]; point (2, m, 3) [m]
            (NaN without contact); moment (2, m, 3) about ``point`` [N m]; count (2, m);
            the deepest penetration [m].
        """
        mm = self.fingers[SIDES[0]].m
        F = np.zeros((2, mm, 3))
        count = np.zeros((2, mm), int)
        items, depth = self._phalanx_contacts()
        for slot, force, _ in items:
            F[slot] += force
            count[slot] += 1
        P = np.full((2, mm, 3), np.nan)
        M = np.zeros((2, mm, 3))
        for slot in {slot for slot, _, _ in items}:
            mine = [(f, p) for (s, f, p) in items if s == slot]
            w = np.array([max(np.linalg.norm(f), 1e-300) for f, _ in mine])
            P[slot] = sum(wk * p for wk, (_, p) in zip(w, mine)) / w.sum()
            M[slot] = sum(np.cross(p - P[slot], f) for f, p in mine)
        return F, P, M, count, depth

    def _phalanx_contacts(
        self,
    ) -> tuple[list[tuple[tuple[int, int], np.ndarray, np.ndarray]], float]:
        """``[((side index, phalanx), force by the phalanx [N], point [m])]`` for every
        MuJoCo contact touching a phalanx (twice for phalanx on phalanx), and the deepest
        penetration [m]."""
        mujoco = _mujoco()
        m, d = self.model, self.data
        items = []
        depth = 0.0
        out = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            slots = [self._body_slot.get(int(m.geom_bodyid[g])) for g in (c.geom1, c.geom2)]
            if slots == [None, None]:
                continue
            mujoco.mj_contactForce(m, d, i, out)
            frame = np.asarray(c.frame).reshape(3, 3)  # rows: normal (geom1 -> geom2), t1, t2
            on_geom2 = frame.T @ out[:3]  # force geom1 exerts on geom2 [N]
            for slot, by_this in zip(slots, (on_geom2, -on_geom2)):
                if slot is not None:
                    items.append((slot, by_this, np.array(c.pos)))
            depth = max(depth, -float(c.dist))
        return items, depth

    # ------------------------------------------------------------------ run
    def run(self, progress=None) -> GraspRecord:
        """Ramp the tendon, hold, and record (see :class:`SimSettings`).

        The hold lasts ``settle_time``, then goes on until the largest joint speed is
        below ``rest_speed`` (at most ``rest_timeout`` more); the last sample is the
        state where it stopped, at rest unless :attr:`GraspRecord.at_rest` says not.

        Args:
            progress: Optional callable ``progress(fraction)`` called at each record.

        Returns:
            The :class:`GraspRecord`.
        """
        mujoco = _mujoco()
        m, d, s = self.model, self.data, self.settings
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        steps = round(s.duration / s.timestep)
        longest = round(s.longest / s.timestep)
        every = max(1, round(s.record_every / s.timestep))
        rows: dict[str, list] = {k: [] for k in _RECORD_KEYS}
        for k in range(longest + 1):
            done = k == longest or (k >= steps and self._speed() < s.rest_speed)
            if k % every == 0 or done:
                self._record(rows)
                if progress is not None:
                    progress(min(k / steps, 1.0))
            if done:
                break
            d.ctrl[0] = float(s.tendon_force(d.time + s.timestep))
            self._apply_ligaments()
            mujoco.mj_step(m, d)
        fg = self.fingers
        return GraspRecord(
            object=self.object,
            settings=s,
            params=self.params,
            phalanges=tuple((side, fg[side].phalanges) for side in SIDES),
            urdf=self.urdf_text,
            joint_names=self.joint_names,
            **{k: np.array(v) for k, v in rows.items()},
        )

    def _speed(self) -> float:
        """The largest joint speed now [rad/s]."""
        return float(np.abs(self.data.qvel).max()) if self.model.nv else 0.0

    def _record(self, rows: dict[str, list]) -> None:
        mujoco = _mujoco()
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)  # forces and contacts consistent with this state
        F, P, M, count, depth = self.contact_state()
        rows["time"].append(float(d.time))
        rows["f"].append(float(d.actuator_force[0]))
        rows["q"].append(self.half_angles())
        rows["qpos"].append(d.qpos.copy())
        rows["force"].append(F)
        rows["point"].append(P)
        rows["moment"].append(M)
        rows["contacts"].append(count)
        rows["penetration"].append(depth)
        err = (
            np.abs(d.qpos[self._eq_pairs[:, 0]] - d.qpos[self._eq_pairs[:, 1]]).max()
            if len(self._eq_pairs)
            else 0.0
        )
        rows["equality_error"].append(float(err))
        limit = int(mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
        rows["limit_active"].append(bool(np.any(d.efc_type[: d.nefc] == limit)))
        rows["speed"].append(self._speed())


_RECORD_KEYS = (
    "time",
    "f",
    "q",
    "qpos",
    "force",
    "point",
    "moment",
    "contacts",
    "penetration",
    "equality_error",
    "limit_active",
    "speed",
)


def run_grasp(
    obj: str | GraspObject | None,
    settings: SimSettings | None = None,
    params: softhand.SoftHandParameters | Actuation | None = None,
    *,
    urdf_path: str | Path | None = None,
    progress=None,
) -> GraspRecord:
    """Simulate one grasp (or, with ``obj=None``, the free closure) and record it.

    Args:
        obj: ``"rigid30"``, ``"rigid60"``, ``"soft60"``, a :class:`GraspObject`, or
            ``None``.
        settings: Integration and loading (default :class:`SimSettings`).
        params: Ligament and tendon parameters (default ``softhand.DEFAULTS``).
        urdf_path: The gripper URDF (default the bundled one).
        progress: Optional ``progress(fraction)`` callback.

    Raises:
        OptionalDependencyError: MuJoCo is not installed.
    """
    rig = GripperRig(obj, settings, params, urdf_path)
    return rig.run(progress)
