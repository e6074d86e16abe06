"""Whole hands: one Pinocchio model, its planar fingers, one motor for all of them.

A hand URDF is loaded once (:func:`handmodel.description.urdf.load`, every joint independent); its
couplings are sorted into rigid constraints and synergies (:class:`CouplingRoles`); its
fingers are found as the serial chains that leave the palm, and each becomes a
:class:`~handmodel.model.finger.Finger` that shares the hand's model.

What a hand is built from beyond the URDF is a frozen :class:`HandSpec` (roles, held
joints, inputs, palm, contacts, tips, phalanges); :meth:`HandSpec.resolve` lays it out on
a description (:class:`HandLayout`: chains, flexion joints, held values) and
:meth:`Hand.build` builds the hand from it. Variants (:meth:`Hand.with_inputs`,
:meth:`Hand.with_masses`) are builds of a replaced spec or description.

Frames and signs are those of :mod:`handmodel.model.finger`: the base frame is the URDF's root
link; a finger's independent coordinates are the master joints of its rigid couplings
(for a rolling joint, the half angle) [rad]; contact forces are the normal forces each
phalanx exerts on the object [N].

Joints that are not flexion joints of a planar finger are never dropped silently:

* *abduction* joints (the proximal joints of a chain whose axis is not parallel to the
  finger's flexion axis), joints above the palm, and *synergy* joints are held at a value
  and listed in :attr:`Hand.locked`; a joint that follows a synergy (an abduction joint
  with a ``<mimic>`` on the synergy joint) is held where the synergy puts it;
* joints named in ``inputs=`` are held at a value the caller sets per posture with
  :meth:`Hand.with_inputs`, listed in :attr:`Hand.inputs`.

The tendon of an under-actuated hand is one motor for every finger:
:class:`~handmodel.terms.transmission.HandTransmission` holds the moment arms [m]
(generalised force per newton of tendon force) on every independent coordinate of every
finger, and :class:`~handmodel.estimation.hand.HandEstimator` solves every finger's
balance ``J_r^T lambda = r f - E - G`` under the same tendon force.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence

import numpy as np

from .._validation import as_batch
from ..description import urdf as _urdf
from ..description.limits import URDFLimits
from ..exceptions import ParameterError, UnknownNameError
from ..terms import transmission as _transmission
from ..terms.transmission import HandTransmission
from . import shared as _shared
from ._hand_fingers import build_fingers, held_joints
from .coupling import Coupling
from .finger import Finger
from .hand_spec import HandLayout, HandSpec
from .inertia import with_inertias
from .plugins import SynergyPlugin
from .roles import CouplingRoles, CouplingSplit

__all__ = ["Hand", "HandLayout", "HandSpec"]


# ---------------------------------------------------------------------- the hand
class Hand:
    """A whole under-actuated hand: one model, several planar fingers.

    Build one with :meth:`from_urdf` (or :meth:`build` from a :class:`HandSpec`).

    Attributes:
        robot: The loaded URDF and its Pinocchio model (shared by every finger).
        model: The Pinocchio model.
        fingers: ``{name: Finger}`` in the order they leave the palm(s).
        chains: ``{name: joints}``, the whole chain of each finger, base to tip
            (abduction joints included).
        coupling: Rigid constraints over every model joint, coordinates = every finger's
            independent coordinates, the other joints held at their values.
        split: How the couplings were sorted (rigid constraints, synergies).
        locked: ``{joint: value}`` [rad] of every movable joint held fixed that is not
            an input: synergy joints, abduction joints, joints above the palm, and every
            joint that follows a held joint (``<mimic>``), each at its true value.
        held_reasons: ``{joint: reason}``, why each joint of :attr:`locked` is held.
        linkages: ``{link: joint}`` of the passive bars of a closed-chain linkage (a
            one-link chain from the palm that follows a finger's first joint, nothing
            below it: the Robotiq inner knuckles), which are not fingers; their joints
            follow their master in :attr:`coupling`.
        inputs: ``{joint: value}`` [rad] of the joints the caller drives (see
            :meth:`with_inputs`).
        palms: The links the fingers leave.
        plugins: Synergy plugin blocks read from the file.
        spec: The :class:`HandSpec` the hand was built from.
        shared: ``{coordinate: (finger, ...)}``, the coordinates two or more fingers
            share (a rigid coupling ties their joints to one master: one motor across
            fingers, as on a Robotiq gripper; :mod:`handmodel.model.shared`). Such a
            coordinate is one entry of the hand vector, and its balance involves every
            one of those fingers' contacts: estimate them together with
            :class:`~handmodel.estimation.shared.SharedHandEstimator`.
        indices: ``{finger: (n_f,) int}``, where each finger's coordinates sit in the
            hand vector.
        slices: ``{finger: slice}`` of the hand vector (an index array where a finger's
            coordinates are not consecutive there).
    """

    def __init__(
        self,
        robot: _urdf.RobotDescription,
        fingers: Mapping[str, Finger],
        chains: Mapping[str, Sequence[str]],
        coupling: Coupling,
        split: CouplingSplit,
        locked: Mapping[str, float],
        inputs: Mapping[str, float],
        palms: Sequence[str],
        plugins: Sequence[SynergyPlugin] = (),
        *,
        spec: HandSpec | None = None,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.fingers = dict(fingers)
        self.chains = {k: tuple(v) for k, v in chains.items()}
        self.coupling = coupling
        self.split = split
        self.locked = dict(locked)
        self.held_reasons = {j: "held" for j in self.locked}
        self.linkages: dict[str, str] = {}
        self.inputs = dict(inputs)
        self.palms = tuple(palms)
        self.plugins = tuple(plugins)
        self.spec = spec if spec is not None else HandSpec(locked=locked, inputs=inputs)
        self.shared = _shared.shared_coordinates(self.fingers)
        self.indices = _shared.finger_indices(self.fingers, self.coordinate_names)
        self.slices = {k: _shared.as_slice(v) for k, v in self.indices.items()}

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        couplings: CouplingRoles | Mapping[str, object] | None = None,
        *,
        package_dirs: Sequence[str] | None = None,
        locked: Mapping[str, float] | None = None,
        inputs: Sequence[str] | Mapping[str, float] = (),
        palm: str | None = None,
        contacts: Mapping[str, Mapping[str, object]] | None = None,
        tips: Mapping[str, object] | None = None,
        phalanges: Mapping[str, Sequence[str]] | None = None,
        closing: Mapping[str, int] | None = None,
        xacro_args: Mapping[str, object] | None = None,
        allow_paths: Sequence[str] = (),
        limits: URDFLimits | None = None,
    ) -> Hand:
        """Load a hand from a URDF (or xacro) file.

        Args:
            path: The ``.urdf`` file, or a ``.xacro`` file (extra ``xacro``).
            couplings: A :class:`CouplingRoles`; or ``{joint: (master, multiplier,
                offset)}`` rigid couplings added to the default roles; default
                :class:`CouplingRoles()` (SoftHand-style names). When the file carries
                a synergy plugin block and the roles give no synergy ratios, the
                plugin's ``synS_*`` ratios are used.
            package_dirs: Folders for ``package://`` paths (meshes, for the viewer and
                to find fingertips from geometry).
            allow_paths: Further folders mesh paths may point into (see
                :func:`handmodel.description.urdf.load`).
            limits: Bounds on the file (size, links, joints, depth), default
                :class:`~handmodel.description.limits.URDFLimits` ().
            locked: ``{joint: value}`` [rad] for held joints (synergy joints default to
                0; a joint following a synergy follows its held value; others 0).
            inputs: Joints the caller drives (abduction, say), with optional initial
                values ``{joint: value}`` [rad].
            palm: Keep only the fingers leaving this link (a file with two hands).
            contacts: ``{finger: {link: (point, direction)}}`` non-default contacts.
            tips: ``{finger: link name or (3,) point [m] in the distal link frame}``
                (or one value for every finger), for fingers whose distal phalanx has no
                tip link and no geometry.
            phalanges: ``{finger: [links]}`` to choose a finger's phalanges.
            closing: ``{finger: +1 | -1}``: the side a finger closes toward (+1:
                its coordinates grow); default: decided from the file
                (:mod:`handmodel.model.closing`), see :attr:`Finger.closing`.
            xacro_args: ``{name: value}`` for a xacro file's ``<xacro:arg>``s.

        Raises:
            URDFError: The file cannot be read (or a xacro file cannot be expanded).
            ParameterError: A ``closing`` value is not +1 or -1.
            CouplingError, UnknownNameError: A coupling spec is inconsistent or names an
                unknown joint.
            FingerError: No finger found, a finger chain branches, a named palm does not
                exist, or a phalanx cannot be measured.
        """
        robot = _urdf.load(
            path, package_dirs, allow_paths=allow_paths, limits=limits, xacro_args=xacro_args
        )
        return cls.from_description(
            robot,
            couplings,
            locked=locked,
            inputs=inputs,
            palm=palm,
            contacts=contacts,
            tips=tips,
            phalanges=phalanges,
            closing=closing,
        )

    @classmethod
    def from_description(
        cls,
        robot: _urdf.RobotDescription,
        couplings: CouplingRoles | Mapping[str, object] | None = None,
        *,
        locked: Mapping[str, float] | None = None,
        inputs: Sequence[str] | Mapping[str, float] = (),
        palm: str | None = None,
        contacts: Mapping[str, Mapping[str, object]] | None = None,
        tips: Mapping[str, object] | None = None,
        phalanges: Mapping[str, Sequence[str]] | None = None,
        closing: Mapping[str, int] | None = None,
    ) -> Hand:
        """Build a hand from an already loaded URDF (see :meth:`from_urdf`)."""
        spec = HandSpec(
            closing=closing or {},
            roles=couplings,
            locked=locked or {},
            inputs=inputs,
            palm=palm,
            contacts=contacts or {},
            tips=tips,
            phalanges=phalanges or {},
        )
        return cls.build(robot, spec)

    @classmethod
    def build(cls, robot: _urdf.RobotDescription, spec: HandSpec) -> Hand:
        """Build a hand from a loaded URDF and a :class:`HandSpec`.

        Raises:
            CouplingError, UnknownNameError, FingerError: As :meth:`from_urdf`; also a
                finger named in ``contacts``, ``tips`` or ``phalanges`` that the hand
                does not have.
        """
        layout = spec.resolve(robot)
        locked = dict(layout.locked)
        values = {**locked, **spec.inputs}
        for j, m in layout.followers.items():
            locked[j] = values[j] = m.multiplier * values[m.master] + m.offset
        full = layout.split.coupling(values)
        fingers = build_fingers(robot, full, layout.flexion, spec, layout.split, layout.reasons)
        # every finger's coordinates in the hand coupling, each once (a coordinate
        # several fingers share, one motor across fingers, is one column)
        coords = list(_shared.hand_coordinates(fingers))
        rest = {c: 0.0 for c in full.coordinate_names if c not in coords}
        coupling = full.select(coords, rest)  # free joints of no finger: held at 0
        locked, reasons = held_joints(coupling, spec.inputs, layout.reasons, layout.split, rest)
        hand = cls(
            robot,
            fingers,
            layout.chains,
            coupling,
            layout.split,
            locked,
            spec.inputs,
            layout.palms,
            layout.plugins,
            spec=spec,
        )
        hand.held_reasons = reasons
        hand.linkages = dict(layout.linkages)
        return hand

    # ------------------------------------------------------------------ variants
    def with_inputs(self, values: Mapping[str, float]) -> Hand:
        """The same hand with its input joints at new values [rad].

        Raises:
            UnknownNameError: A name is not one of :attr:`inputs`.
        """
        new = dict(self.inputs)
        for j, v in values.items():
            if j not in self.inputs:
                raise UnknownNameError(
                    "input joint", j, self.inputs, "declare it with inputs=[...] at load time"
                )
            new[j] = float(v)
        return type(self).build(self.robot, dataclasses.replace(self.spec, inputs=new))

    def with_masses(
        self,
        masses: Mapping[str, float],
        *,
        com: Mapping[str, Sequence[float]] | None = None,
        inertia: Mapping[str, Sequence[float]] | None = None,
    ) -> Hand:
        """The same hand with new link inertias (for files whose masses are not physical).

        Args:
            masses: ``{link: mass}`` [kg], > 0.
            com: ``{link: (x, y, z)}`` centre of mass in the link frame [m]; default:
                unchanged.
            inertia: ``{link: (ixx, iyy, izz, ixy, ixz, iyz)}`` about the centre of mass
                [kg m^2]; default: the file's tensor scaled by new mass / old mass (same
                shape, uniform density).

        Raises:
            UnknownNameError: A link does not exist.
            ParameterError: A mass is not positive, a vector has the wrong size, or the
                link has no inertia to scale and none is given.
        """
        robot = with_inertias(self.robot, masses, com=com, inertia=inertia)
        return type(self).build(robot, self.spec)

    # ------------------------------------------------------------------ sizes, names
    @property
    def n(self) -> int:
        """Independent coordinates of all fingers together (a shared one counted once)."""
        return len(self.coordinate_names)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Every finger's coordinates, fingers in order, each once (see :attr:`shared`)."""
        return _shared.hand_coordinates(self.fingers)

    @property
    def synergy_joints(self) -> tuple[str, ...]:
        """The model's synergy joints (held, see :attr:`locked`)."""
        return self.split.synergy_joints

    def finger(self, name: str) -> Finger:
        """The finger called ``name``."""
        try:
            return self.fingers[name]
        except KeyError:
            raise UnknownNameError("finger", name, self.fingers) from None

    def __getitem__(self, name: str) -> Finger:
        return self.finger(name)

    def __repr__(self) -> str:
        parts = ", ".join(f"{k}: n={f.n}, m={f.m}" for k, f in self.fingers.items())
        return f"Hand({parts}; locked={len(self.locked)}, inputs={list(self.inputs)})"

    # ------------------------------------------------------------------ coordinates
    def split_q(self, q) -> dict[str, np.ndarray]:
        """``{finger: q_finger}`` from the hand's coordinate vector (n,) or (N, n)."""
        arr, single = as_batch(q, self.n, "q")
        return {k: (arr[0, s] if single else arr[:, s]) for k, s in self.slices.items()}

    def join_q(self, q: Mapping[str, object]) -> np.ndarray:
        """The hand's coordinate vector from ``{finger: q_finger}`` (every finger given).

        Raises:
            UnknownNameError: A finger is unknown or missing.
        """
        for k in q:
            if k not in self.fingers:
                raise UnknownNameError("finger", k, self.fingers)
        missing = [k for k in self.fingers if k not in q]
        if missing:
            raise UnknownNameError("finger", missing[0], self.fingers, "join_q needs every finger")
        parts, single = [], True
        for k, f in self.fingers.items():
            arr, s = as_batch(q[k], f.n, f"q[{k!r}]")
            parts.append(arr)
            single &= s
        sizes = {len(p) for p in parts}
        if len(sizes) != 1:
            raise ParameterError(f"fingers have different sample counts: {sorted(sizes)}")
        given = dict(zip(self.fingers, parts))
        out = _shared.join(given, self.indices, self.n, self.shared, self.coordinate_names)
        return out[0] if single else out

    def _per_finger(self, q) -> tuple[dict[str, np.ndarray], bool]:
        if isinstance(q, Mapping):
            for k in q:
                if k not in self.fingers:
                    raise UnknownNameError("finger", k, self.fingers)
            out, single = {}, True
            for k, f in self.fingers.items():
                if k not in q:
                    raise UnknownNameError("finger", k, self.fingers, "give every finger's q")
                arr, s = as_batch(q[k], f.n, f"q[{k!r}]")
                out[k] = arr
                single &= s
            return out, single
        arr, single = as_batch(q, self.n, "q")
        return {k: arr[:, s] for k, s in self.slices.items()}, single

    def finger_coordinates(self, q) -> dict[str, np.ndarray]:
        """``{finger: q_finger}`` [rad] from the hand vector (n,) or (N, n), or from
        ``{finger: q_finger}`` (every finger given): (n_f,) each for one posture,
        (N, n_f) for N postures.

        Raises:
            UnknownNameError: A finger of the mapping is unknown or missing.
            InputError: A vector has the wrong size.
        """
        qs, single = self._per_finger(q)
        return {k: v[0] if single else v for k, v in qs.items()}

    def full_configuration(self, q) -> np.ndarray:
        """Model joint vector(s) [rad], Pinocchio's order, from the hand coordinates."""
        return self.coupling.full(q)

    def reduced_jacobians(self, q) -> dict[str, np.ndarray]:
        """``{finger: J_r^T}`` (n_f, m_f) or (N, n_f, m_f) [m]."""
        qs, single = self._per_finger(q)
        out = {k: self.fingers[k].reduced_jacobian(v) for k, v in qs.items()}
        return {k: v[0] for k, v in out.items()} if single else out

    def gravity(self, q, g=(0.0, 0.0, -9.81)) -> dict[str, np.ndarray]:
        """``{finger: S^T g_full}`` [N m], Pinocchio's sign (see :meth:`Finger.gravity`)."""
        qs, single = self._per_finger(q)
        out = {k: self.fingers[k].gravity(v, g) for k, v in qs.items()}
        return {k: v[0] for k, v in out.items()} if single else out

    # ------------------------------------------------------------------ synergy, tendon
    def synergy_ratios(self) -> dict[str, np.ndarray]:
        """``{finger: (n_f,)}`` synergy ratio of each coordinate [rad per unit of
        synergy]: ``d q / d sigma`` along the synergy (zero where none is known)."""
        return {k: self.split.ratios(f.coupling) for k, f in self.fingers.items()}

    def transmission(self, moment_arm: float) -> HandTransmission:
        """Moment arms from one tendon radius ``rho`` [m] on every revolute joint: ``rho *
        sum_j S[j, k]`` on coordinate ``k`` (see
        :func:`~handmodel.terms.transmission.tendon_transmission`).

        Raises:
            ParameterError: ``moment_arm`` is not a positive number.
        """
        return _transmission.tendon_transmission(self.fingers, moment_arm)

    def synergy_transmission(self, stiffness, closing_force: float) -> HandTransmission:
        """Moment arms ``r = K s / F`` [m] from the synergy ratios ``s``, where the synergy
        is the free closure of a hand with linear springs ``K`` reaching ``sigma = 1`` at
        the tendon force ``F`` (see
        :func:`~handmodel.terms.transmission.synergy_transmission`).

        Args:
            stiffness: ``{finger: (n_f,)}`` [N m/rad] (or one number for every
                coordinate), the diagonal of ``K`` per finger.
            closing_force: ``F`` [N], > 0.

        Raises:
            ParameterError: Sizes do not match, values are not finite or ``F <= 0``, or
                a finger has no synergy ratio at all.
        """
        return _transmission.synergy_transmission(
            self.fingers, self.synergy_ratios(), stiffness, closing_force
        )

    def plugin_stiffness(self) -> dict[str, np.ndarray]:
        """``{finger: (n_f,)}`` coordinate stiffness [N m/rad] from the plugin's ``k_*``
        tags: ``sum_j k_j S[j, k]^2`` over the joints of each coordinate, the
        ``*_virtual_joint`` halves taking their twin's ``k`` (the plugin springs both).

        Raises:
            ParameterError: The file has no plugin block with stiffnesses.
        """
        k_joint = {j: v for p in self.plugins for j, v in p.stiffness.items()}
        return _transmission.plugin_stiffness(self.fingers, k_joint, self.split.rigid)
