"""A planar under-actuated finger: phalanges, contacts, reduced Jacobian and gravity.

Frames and signs:

* The *base frame* is the frame of the URDF's root link (Pinocchio's world). Positions,
  directions and gravity are expressed in it unless a docstring says otherwise.
* ``q`` is the vector of independent coordinates [rad], the masters of the coupling
  (see :mod:`handmodel.model.coupling`); for a rolling (CORE) joint written as two revolute
  halves plus a ``<mimic>`` twin, it is the *half* angle, and its generalised force is
  the sum of the torques on both halves.
* Joint axes are taken as written in the URDF. A finger's *closing sign* ``s``
  (:attr:`Finger.closing`, :mod:`handmodel.model.closing`) says whether its coordinates
  grow (+1) or shrink (-1) as it closes, decided from the file or given. The default
  contact normal of a phalanx is ``+-(axis x u)`` (``u`` the unit vector along the
  phalanx), the side the phalanx moves toward as the finger closes: its palmar side
  (``s (axis x u)`` for a phalanx turned by its own coordinate). Contact forces are the
  forces the phalanges exert on the object along that normal; the object's reaction on
  the finger is their opposite.
* ``reduced_jacobian(q)[i, j]`` is the generalised force on coordinate ``i`` produced by
  a unit force on phalanx ``j`` at its contact point along its contact direction,
  ``(J_full S)^T n``: the matrix ``J_r^T`` of the paper's eq. (22). Equilibrium with
  contact forces ``lambda >= 0`` reads ``J_r^T lambda = r f - E(q) - G(q)``.
* ``gravity(q, g)`` is the generalised force gravity exerts, with the sign Pinocchio
  uses (the torque the actuators must supply to hold the posture), ``S^T g_full``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .._validation import as_batch
from ..description import urdf as _urdf
from ..description.limits import URDFLimits
from ..description.precision import axis_rounding
from ..description.tree import (
    Phalanx,
    chain_tolerance,
    check_planar,
    joint_axes,
    measure_phalanges,
    serial_chain,
)
from ..exceptions import (
    ContactError,
    FingerError,
    UnknownNameError,
)
from ._chain import ChainMaps, chain_maps, held_above
from ._kinematics import FingerKinematics
from .backends._choice import choose_backend, select_backend
from .backends.base import KinematicsBackend
from .backends.pinocchio import PinocchioBackend
from .closing import Closing, decide, orient
from .contact import Contact, contacts_for
from .coupling import Coupling, CouplingSpec, coupling_for


class Finger(FingerKinematics):
    """A planar serial finger with coupled joints, built on a Pinocchio model.

    Build one with :meth:`from_urdf` or :meth:`from_description`. The Pinocchio model has
    every URDF joint independent; the :class:`~handmodel.model.coupling.Coupling` maps
    the finger's ``n`` independent coordinates to it, and joints outside the finger are
    locked. The kinematics are evaluated by a backend
    (:mod:`~handmodel.model.backends`) chosen once, when the finger is built; the
    evaluations (:meth:`kinematics`, :meth:`contact_frames`, :meth:`reduced_jacobian`,
    :meth:`contact_problem`, :meth:`gravity`, ...) are those of its base class
    (``handmodel.model._kinematics``).

    Args:
        robot: The loaded URDF.
        coupling: ``q_full = S q + c`` over every model joint.
        joints: The finger's movable joints, base to tip.
        phalanges: The measured phalanges, base to tip.
        contacts: One contact per phalanx, in the same order.
        name: A label for messages and viewers.
        backend: ``"auto"`` (default): the compiled planar chain where the finger
            compiles, else Pinocchio; ``"planar"``: the planar chain or an error;
            ``"pinocchio"``: Pinocchio only.
        closing: The closing sign the phalanges' normals were oriented by (default
            ``Closing()``: +1).
        held_reasons: ``{joint: reason}`` for the held joints whose reason the builder
            knows (see :attr:`held_reasons`).
        maps: The chain's angle and limit maps when the builder has computed them
            already (:meth:`from_description` does, to decide the closing side);
            default: computed here.

    Attributes:
        robot: The loaded URDF and its full Pinocchio model.
        model: The full Pinocchio model (``robot.model``): every URDF joint
            independent, the base frame its world frame.
        coupling: ``q_full = S q + c`` over every model joint.
        name: A label for messages and viewers.
        joints: The finger's movable joints, base to tip.
        phalanx_info: One :class:`~handmodel.description.tree.Phalanx` per phalanx, base
            to tip: its link, parent joint, start, end, direction, palmar normal and
            length, in its link frame [m] (see also :attr:`phalanx_directions`,
            :attr:`phalanx_starts`, :attr:`phalanx_lengths`).
        phalanges: Link names of the phalanges, base to tip.
        contacts: One :class:`Contact` per phalanx, in the same order.
        base: The base frame's link (the URDF root).
        flexion_axis: (3,) unit flexion axis in the base frame.
        closing: The :class:`~handmodel.model.closing.Closing` sign (+1: coordinates
            grow as the finger closes) and the rule that decided it.
        lower: (n,) lower limit of each coordinate [rad], from the URDF limits of the
            finger joints that coordinate alone moves (``-inf`` where there is none).
        upper: (n,) upper limit of each coordinate [rad] (``inf`` where there is none).
        reference: The :class:`~handmodel.model.backends.pinocchio.PinocchioBackend`,
            used for ``backend="pinocchio"`` and wherever the planar chain is refused.
        backend: The backend ``backend="auto"`` uses: the compiled
            :class:`~handmodel.model.backends.planar.PlanarChain` when the finger
            compiles and agrees with the reference, else :attr:`reference`.
        planar_reason: Why there is no planar chain (empty when :attr:`backend` is
            one); a planar chain without gravity says why in its ``gravity_reason``.
        axis_tolerance: Sine of the largest angle between two of its joint axes taken
            as parallel, scaled to the file's written precision
            (:func:`~handmodel.description.tree.chain_tolerance`); the compiled planar
            chain admits the file's own rounding
            (:func:`~handmodel.description.precision.axis_rounding`).
        held: ``{joint: value}`` [rad] of every movable joint above a phalanx that
            no coordinate of the finger moves (abduction joints, joints above the palm,
            followers of held joints), at its true value.
        held_reasons: ``{joint: reason}`` for every joint of :attr:`held`.

    Raises:
        ContactError: The contacts are not one per phalanx, in phalanx order.
        ParameterError: ``backend`` is not one of
            :data:`~handmodel.model.backends.BACKENDS`.
        FingerError: ``backend="planar"`` for a finger that does not compile.
    """

    def __init__(
        self,
        robot: _urdf.RobotDescription,
        coupling: Coupling,
        joints: Sequence[str],
        phalanges: Sequence[Phalanx],
        contacts: Sequence[Contact],
        name: str = "finger",
        *,
        backend: str = "auto",
        closing: Closing | None = None,
        held_reasons: Mapping[str, str] | None = None,
        maps: ChainMaps | None = None,
    ) -> None:
        joints, phalanges, contacts = tuple(joints), tuple(phalanges), tuple(contacts)
        if [c.link for c in contacts] != [p.link for p in phalanges]:
            raise ContactError("contacts must be given one per phalanx, in phalanx order")
        axes = joint_axes(robot, joints, coupling.c)
        rows = [coupling.S[coupling.joint_names.index(j)] for j in joints]
        first = next((k for k, r in enumerate(rows) if np.any(r != 0)), 0)
        flexion_axis = axes[first] / np.linalg.norm(axes[first])
        reference = PinocchioBackend(robot, coupling, phalanges)
        held = held_above(robot, coupling, phalanges)
        rounding = axis_rounding(robot, joints[first:])
        chosen, reason = choose_backend(reference, flexion_axis, backend, name, rounding)
        if maps is None:
            maps = chain_maps(
                robot, coupling, joints, phalanges, np.sign(axes @ flexion_axis), name=name
            )

        self.robot = robot
        self.model = robot.model
        self.coupling = coupling
        self.name = name
        self.joints = joints
        self.phalanx_info = phalanges
        self.phalanges = tuple(p.link for p in phalanges)
        self.contacts = contacts
        self.base = robot.root_link
        self.flexion_axis = flexion_axis
        self.closing = closing if closing is not None else Closing()
        self.lower, self.upper = maps.lower, maps.upper
        self.reference = reference
        self.backend: KinematicsBackend = chosen
        self.planar_reason = reason
        self.axis_tolerance = chain_tolerance(robot, joints[first:])
        self.held = held
        given = dict(held_reasons or {})
        self.held_reasons = {
            j: given.get(j, "held fixed by the coupling (locked=, or no coordinate moves it)")
            for j in held
        }
        self._maps = maps
        self._contact_points = _frozen([c.point for c in contacts])
        self._contact_directions = _frozen([c.direction for c in contacts])

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        contacts: Mapping[str, object] | None = None,
        *,
        coupling: Coupling | CouplingSpec | None = None,
        use_mimic: bool = True,
        ignore_mimic: Iterable[str] = (),
        locked: Mapping[str, float] | None = None,
        phalanges: Sequence[str] | None = None,
        tip: str | Sequence[float] | None = None,
        package_dirs: Sequence[str] | None = None,
        backend: str = "auto",
        closing: int | Closing | None = None,
        xacro_args: Mapping[str, object] | None = None,
        chain: Sequence[str] | None = None,
        allow_paths: Sequence[str] = (),
        limits: URDFLimits | None = None,
    ) -> Finger:
        """Load a planar under-actuated finger from a URDF (or xacro) file.

        Args:
            path: The ``.urdf`` file, or a ``.xacro`` file (extra ``xacro``).
            contacts: ``{link: (point_xyz, direction_xyz)}`` in the link frame [m], for
                the phalanges whose contact is not the default (midpoint, palmar normal).
            coupling: A :class:`Coupling`, or ``{joint: (master, multiplier, offset)}``
                added to (and overriding) the URDF's ``<mimic>`` tags.
            use_mimic: Read the URDF's ``<mimic>`` tags as rigid couplings.
            ignore_mimic: Joints whose ``<mimic>`` is not a constraint.
            locked: ``{joint: angle}`` [rad] for model joints held fixed.
            phalanges: The phalanx links, base to tip; default: every child link of a
                finger joint that has geometry (massless, geometry-free links are the
                virtual links of rolling joints).
            tip: The distal phalanx's far end: a link fixed to it, or a point in its frame
                [m]. Default: a link fixed to the distal phalanx if there is exactly one,
                else the farthest extent of its geometry along the finger.
            package_dirs: Folders for ``package://`` paths (meshes) and a xacro file's
                ``$(find pkg)``.
            allow_paths: Further folders mesh paths may point into (see
                :func:`handmodel.description.urdf.load`).
            limits: Bounds on the file (size, links, joints, depth), default
                :class:`~handmodel.description.limits.URDFLimits` ().
            backend: The kinematics backend, one of
                :data:`~handmodel.model.backends.BACKENDS` (see :class:`Finger`).
            closing: +1 if the finger closes toward positive coordinates, -1 toward
                negative ones; default: decided from the file
                (:mod:`handmodel.model.closing`).
            xacro_args: ``{name: value}`` for a xacro file's ``<xacro:arg>``s.
            chain: The finger's movable joints, base to tip (one serial chain of a
                file that branches); default: the model's only serial chain.

        Raises:
            URDFError: The file cannot be read or is not a valid URDF (or xacro).
            OptionalDependencyError: A ``.xacro`` file without the ``xacro`` extra.
            ParameterError: ``closing`` is not +1 or -1.
            CouplingError: A coupling is inconsistent.
            FingerError: The chain branches, has no joint, or a phalanx has zero length.
            PlanarityError: The flexion axes are not parallel.
            ContactError: A contact names an unknown link or is malformed.
        """
        robot = _urdf.load(
            path, package_dirs, allow_paths=allow_paths, limits=limits, xacro_args=xacro_args
        )
        return cls.from_description(
            robot,
            contacts,
            coupling=coupling,
            use_mimic=use_mimic,
            ignore_mimic=ignore_mimic,
            locked=locked,
            phalanges=phalanges,
            tip=tip,
            backend=backend,
            closing=closing,
            chain=chain,
        )

    @classmethod
    def from_description(
        cls,
        robot: _urdf.RobotDescription,
        contacts: Mapping[str, object] | None = None,
        *,
        coupling: Coupling | CouplingSpec | None = None,
        use_mimic: bool = True,
        ignore_mimic: Iterable[str] = (),
        locked: Mapping[str, float] | None = None,
        phalanges: Sequence[str] | None = None,
        tip: str | Sequence[float] | None = None,
        chain: Sequence[str] | None = None,
        name: str = "finger",
        backend: str = "auto",
        closing: int | Closing | None = None,
        held_reasons: Mapping[str, str] | None = None,
    ) -> Finger:
        """Build a finger from an already loaded URDF
        (:func:`handmodel.description.load`): what :meth:`from_urdf` does after reading
        the file, and what :class:`~handmodel.Hand` does for each of its fingers.

        Args:
            robot: The loaded description.
            contacts, coupling, use_mimic, ignore_mimic, locked, phalanges, tip: As
                :meth:`from_urdf`.
            chain: The finger's movable joints, base to tip; default: the model's only
                serial chain of movable joints. Joints of it that no coordinate moves
                (``locked=``, or followers of locked joints) are held at their value,
                listed in :attr:`held`, and need not be parallel to the others.
            name: A label for messages and viewers.
            backend: The kinematics backend, one of
                :data:`~handmodel.model.backends.BACKENDS`.
            closing: +1, -1 or a :class:`~handmodel.model.closing.Closing`; default:
                decided from the joint limits (:mod:`handmodel.model.closing`).
            held_reasons: ``{joint: reason}`` shown for held joints (:attr:`held_reasons`).

        Raises:
            FingerError, PlanarityError, CouplingError, ContactError: As :meth:`from_urdf`.
        """
        joints = list(chain) if chain is not None else serial_chain(robot)
        if not joints:
            raise FingerError(
                "the model has no revolute joint; a finger needs at least one flexion joint"
            )
        for j in joints:
            robot.joint(j)  # an unknown name raises UnknownNameError
        full = coupling_for(
            robot,
            joints,
            coupling=coupling,
            use_mimic=use_mimic,
            ignore_mimic=ignore_mimic,
            locked=locked,
        )
        names = robot.movable_joints
        moving = [j for j in joints if np.any(full.S[names.index(j)] != 0)]
        if not moving:
            raise FingerError(
                f"no joint of the chain {joints} moves: every one is held; unlock one",
                joint=joints[0],
            )
        check_planar(robot, moving, full.c)
        infos = measure_phalanges(robot, joints, phalanges, tip, full.c)
        axes = joint_axes(robot, joints, full.c)
        signs = np.sign(axes @ axes[joints.index(moving[0])])
        maps = chain_maps(robot, full, joints, infos, signs, name=name)
        side = decide(Closing.coerce(closing), maps.lower, maps.upper)
        infos = orient(robot, full, infos, side.sign)
        cts = contacts_for(infos, contacts, robot.urdf.link_map)
        return cls(
            robot,
            full,
            joints,
            infos,
            cts,
            name=name,
            backend=backend,
            closing=side,
            held_reasons=held_reasons,
            maps=maps,  # orienting the normals changes no angle or limit
        )

    # ------------------------------------------------------------------ sizes, names
    @property
    def n(self) -> int:
        """Number of independent coordinates."""
        return self.coupling.n

    @property
    def m(self) -> int:
        """Number of phalanges (contacts)."""
        return len(self.phalanges)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names of the independent coordinates (their master joints)."""
        return self.coupling.coordinate_names

    @property
    def S(self) -> np.ndarray:
        """(n_full, n) coupling matrix, ``d q_full / d q``."""
        return self.coupling.S

    # ------------------------------------------------------------------ phalanges
    @property
    def phalanx_starts(self) -> np.ndarray:
        """(m, 3) proximal end of each phalanx (its link frame origin), each in its own
        link frame [m]."""
        return np.array([p.start for p in self.phalanx_info])

    @property
    def phalanx_ends(self) -> np.ndarray:
        """(m, 3) distal end of each phalanx, each in its own link frame [m]."""
        return np.array([p.end for p in self.phalanx_info])

    @property
    def phalanx_directions(self) -> np.ndarray:
        """(m, 3) unit vector along each phalanx, each in its own link frame."""
        return np.array([p.direction for p in self.phalanx_info])

    @property
    def phalanx_lengths(self) -> np.ndarray:
        """(m,) in-plane length of each phalanx [m]."""
        return np.array([p.length for p in self.phalanx_info])

    @property
    def contact_points_local(self) -> np.ndarray:
        """(m, 3) contact point of each phalanx, each in its own link frame [m]
        (read-only)."""
        return self._contact_points

    @property
    def contact_directions_local(self) -> np.ndarray:
        """(m, 3) unit contact direction of each phalanx, each in its own link frame
        (read-only)."""
        return self._contact_directions

    def __repr__(self) -> str:
        return (
            f"Finger({self.name!r}, n={self.n}, phalanges={list(self.phalanges)}, "
            f"coordinates={list(self.coordinate_names)})"
        )

    # ------------------------------------------------------------------ coordinates
    def full_configuration(self, q) -> np.ndarray:
        """Model joint vector(s) ``S q + c`` [rad], in Pinocchio's order."""
        return self.coupling.full(q)

    def relative_angles(self, q) -> np.ndarray:
        """Angle of each phalanx relative to the previous one (the first: to the base).

        The sum of the signed joint angles between them [rad], zero in the URDF's zero
        posture; this is what a pair of IMUs or an encoder per joint measures.

        Returns:
            (m,) or (N, m) angles [rad].
        """
        arr, single = as_batch(q, self.n, "q")
        out = arr @ self._maps.relative.T + self._maps.relative_offset
        return out[0] if single else out

    def from_relative_angles(self, theta) -> np.ndarray:
        """Independent coordinates from relative phalanx angles (inverse of
        :meth:`relative_angles`, least squares where there are more phalanges than
        coordinates).

        Raises:
            FingerError: The relative angles do not determine the coordinates.
        """
        arr, single = as_batch(theta, self.m, "theta")
        A, b = self._maps.relative, self._maps.relative_offset
        if np.linalg.matrix_rank(A) < self.n:
            raise FingerError("the relative phalanx angles do not determine the coordinates")
        q, *_ = np.linalg.lstsq(A, (arr - b).T, rcond=None)
        return q.T[0] if single else q.T

    def within_limits(self, q, tol: float = 1e-9) -> bool | np.ndarray:
        """Whether every finger joint is within its URDF limits (``tol`` [rad] slack).

        Returns:
            bool, or (N,) bools.
        """
        arr, single = as_batch(q, self.n, "q")
        maps = self._maps
        lower, upper = maps.joint_lower, maps.joint_upper
        chain = arr @ maps.St
        chain += maps.c
        ok = np.all((chain >= lower - tol) & (chain <= upper + tol), axis=1)
        return bool(ok[0]) if single else ok

    # ------------------------------------------------------------------ kinematics
    def _select(self, backend: str, gravity: bool = False) -> KinematicsBackend:
        """The backend a call's ``backend=`` keyword names (see :meth:`kinematics`);
        with ``gravity``, one that evaluates gravity."""
        return select_backend(self, backend, gravity)

    def phalanx_index(self, phalanx: int | str) -> int:
        """Index of a phalanx given by index or link name."""
        if isinstance(phalanx, str):
            try:
                return self.phalanges.index(phalanx)
            except ValueError:
                raise UnknownNameError("phalanx", phalanx, self.phalanges) from None
        if not 0 <= int(phalanx) < self.m:
            raise UnknownNameError("phalanx", str(phalanx), map(str, range(self.m)))
        return int(phalanx)


# ---------------------------------------------------------------------- helpers
def _frozen(rows) -> np.ndarray:
    out = np.array(rows, dtype=float)
    out.setflags(write=False)
    return out
