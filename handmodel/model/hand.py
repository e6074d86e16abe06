"""Whole hands: one Pinocchio model, its planar fingers, one motor for all of them.

A hand URDF is loaded once (:func:`handmodel.description.urdf.load`, every joint independent); its
couplings are sorted into rigid constraints and synergies (:class:`CouplingRoles`); its
fingers are found as the serial chains that leave the palm, and each becomes a
:class:`~handmodel.model.finger.Finger` that shares the hand's model.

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
:class:`HandTransmission` holds the moment arms [m] (generalised force per newton of
tendon force) on every independent coordinate of every finger, and
:class:`HandEstimator` solves every finger's balance ``J_r^T lambda = r f - E - G``
under the same tendon force.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence

import numpy as np

from .._validation import as_batch
from ..description import urdf as _urdf
from ..description.tree import find_fingers, finger_names, flexion_suffix
from ..exceptions import CouplingError, FingerError, ParameterError, UnknownNameError
from ..terms.transmission import (
    HandTransmission,  # RELAYOUT-SIBLING
    Transmission,
)
from .coupling import Coupling
from .finger import Finger
from .plugins import SynergyPlugin, read_synergy_plugins
from .roles import CouplingRoles, CouplingSplit


# ---------------------------------------------------------------------- the hand
class Hand:
    """A whole under-actuated hand: one model, several planar fingers.

    Build one with :meth:`from_urdf`.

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
            an input: synergy joints, abduction joints, joints above the palm.
        inputs: ``{joint: value}`` [rad] of the joints the caller drives (see
            :meth:`with_inputs`).
        palms: The links the fingers leave.
        plugins: Synergy plugin blocks read from the file.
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
        _options: Mapping | None = None,
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.fingers = dict(fingers)
        self.chains = {k: tuple(v) for k, v in chains.items()}
        self.coupling = coupling
        self.split = split
        self.locked = dict(locked)
        self.inputs = dict(inputs)
        self.palms = tuple(palms)
        self.plugins = tuple(plugins)
        self._options = dict(_options or {})
        sizes = [f.n for f in self.fingers.values()]
        ends = np.cumsum([0, *sizes])
        self.slices = {
            name: slice(int(a), int(b)) for name, a, b in zip(self.fingers, ends[:-1], ends[1:])
        }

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
    ) -> Hand:
        """Load a hand from a URDF file.

        Args:
            path: The ``.urdf`` file.
            couplings: A :class:`CouplingRoles`; or ``{joint: (master, multiplier,
                offset)}`` rigid couplings added to the default roles; default
                :class:`CouplingRoles()` (SoftHand-style names). When the file carries
                a synergy plugin block and the roles give no synergy ratios, the
                plugin's ``synS_*`` ratios are used.
            package_dirs: Folders for ``package://`` paths (meshes, for the viewer and
                to find fingertips from geometry).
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

        Raises:
            URDFError: The file cannot be read.
            CouplingError, UnknownNameError: A coupling spec is inconsistent or names an
                unknown joint.
            FingerError: No finger found, a finger chain branches, a named palm does not
                exist, or a phalanx cannot be measured.
        """
        robot = _urdf.load(path, package_dirs)
        return cls.from_description(
            robot,
            couplings,
            locked=locked,
            inputs=inputs,
            palm=palm,
            contacts=contacts,
            tips=tips,
            phalanges=phalanges,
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
    ) -> Hand:
        """Build a hand from an already loaded URDF (see :meth:`from_urdf`)."""
        names = robot.movable_joints
        if couplings is None:
            roles = CouplingRoles()
        elif isinstance(couplings, CouplingRoles):
            roles = couplings
        elif isinstance(couplings, Mapping):
            roles = CouplingRoles(rigid=couplings)
        else:
            raise CouplingError(
                "couplings must be a CouplingRoles or a mapping {joint: (master, multiplier, "
                f"offset)}}, got {type(couplings).__name__}"
            )
        plugins = read_synergy_plugins(robot)
        if plugins and not roles.synergy:
            ratios = {j: v for p in plugins for j, v in p.ratios.items() if j not in roles.rigid}
            roles = dataclasses.replace(roles, synergy=ratios)
        split = roles.resolve(names, robot.mimics)

        locked = {str(k): float(v) for k, v in (locked or {}).items()}
        input_values = (
            {str(k): float(v) for k, v in inputs.items()}
            if isinstance(inputs, Mapping)
            else {str(k): 0.0 for k in inputs}
        )
        for j in [*locked, *input_values]:
            if j not in names:
                raise UnknownNameError(
                    "joint", j, names, "locked= and inputs= must name revolute joints"
                )
        both = sorted(set(locked) & set(input_values))
        if both:
            raise CouplingError(
                f"joint {both[0]!r} is both locked and an input; choose one", joint=both[0]
            )

        palms, found, above = find_fingers(robot, split.synergy_joints)
        if palm is not None:
            if palm not in robot.urdf.link_map:
                raise UnknownNameError("link", palm, robot.urdf.link_map, "palm must name a link")
            if palm not in palms:
                raise FingerError(
                    f"no finger leaves link {palm!r}; fingers leave: {', '.join(palms)}",
                    link=palm,
                )
            found = [(p, chain) for p, chain in found if p == palm]
            palms = [palm]
        if not found:
            raise FingerError(
                "no finger found: the model has no serial chain of revolute joints leaving "
                "a palm; load a single finger with Finger.from_urdf"
            )

        chains, flexion, held = {}, {}, {}
        labels = finger_names([chain for _, chain in found])
        for (_p, chain), label in zip(found, labels):
            chains[label] = chain
            flex = flexion_suffix(robot, chain)
            flexion[label] = flex
            for j in chain[: len(chain) - len(flex)]:
                held[j] = True
        for j in above:
            held[j] = True
        for j in split.synergy_joints:
            held[j] = True
        # held joints that follow a synergy joint follow its held (or input) value
        followers = {
            j: m
            for j, m in split.synergy.items()
            if j in held
            and j not in locked
            and j not in input_values
            and m.master in split.synergy_joints
        }
        locked_all: dict[str, float] = {}
        for j in names:
            if j in input_values:
                continue
            if j in locked:
                locked_all[j] = locked[j]
            elif j in held:
                locked_all[j] = 0.0
        options = {
            "roles": roles,
            "contacts": dict(contacts or {}),
            "tips": dict(tips or {}) if isinstance(tips, Mapping) or tips is None else tips,
            "phalanges": dict(phalanges or {}),
            "palm": palm,
            "user_locked": locked,
            "followers": followers,
        }
        return cls._assemble(
            robot, split, chains, flexion, locked_all, input_values, palms, plugins, options
        )

    @classmethod
    def _assemble(
        cls, robot, split, chains, flexion, locked_all, input_values, palms, plugins, options
    ) -> Hand:
        locked_all = dict(locked_all)
        values = {**locked_all, **input_values}
        for j, m in options["followers"].items():
            locked_all[j] = values[j] = m.multiplier * values[m.master] + m.offset
        full = split.coupling(values)
        if not isinstance(options["tips"], Mapping):
            options = {**options, "tips": {label: options["tips"] for label in flexion}}
        for key in ("contacts", "tips", "phalanges"):
            unknown = set(options[key]) - set(flexion)
            if unknown:
                raise UnknownNameError("finger", sorted(unknown)[0], flexion, f"in {key}=")
        fingers = {}
        for label, flex in flexion.items():
            try:
                fingers[label] = Finger.from_description(
                    robot,
                    options["contacts"].get(label),
                    coupling=full,
                    chain=flex,
                    name=label,
                    tip=options["tips"].get(label),
                    phalanges=options["phalanges"].get(label),
                )
            except FingerError as e:
                raise type(e)(f"finger {label!r}: {e}", joint=e.joint, link=e.link) from e
        # every finger's coordinates in the hand coupling, in finger order
        coords = [c for f in fingers.values() for c in f.coordinate_names]
        if len(set(coords)) != len(coords):
            dup = next(c for c in coords if coords.count(c) > 1)
            raise CouplingError(
                f"coordinate {dup!r} moves joints of two fingers; a rigid coupling ties "
                "fingers together: give the fingers separate couplings",
                joint=dup,
            )
        rest = {c: 0.0 for c in full.coordinate_names if c not in coords}
        hand_coupling = full.select(coords, rest)
        locked_all.update(rest)  # free joints of no finger: held at 0, and reported
        return cls(
            robot,
            fingers,
            chains,
            hand_coupling,
            split,
            locked_all,
            input_values,
            palms,
            plugins,
            _options={**options, "flexion": flexion},
        )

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
        o = self._options
        return self._assemble(
            self.robot,
            self.split,
            self.chains,
            o["flexion"],
            self.locked,
            new,
            self.palms,
            self.plugins,
            o,
        )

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
        import pinocchio as pin
        from lxml import etree

        com, inertia = dict(com or {}), dict(inertia or {})
        root = etree.fromstring(self.robot.xml.encode())
        links = {e.get("name"): e for e in root.findall("link")}
        for link in {*masses, *com, *inertia}:
            if link not in links:
                raise UnknownNameError("link", link, links, "with_masses names links")
            if link not in masses:
                raise ParameterError(f"link {link!r}: give its mass too (masses={{...}}) [kg]")
        for link, mass in masses.items():
            mass = float(mass)
            if not (np.isfinite(mass) and mass > 0):
                raise ParameterError(f"link {link!r}: mass must be > 0 [kg], got {mass}")
            el = links[link]
            inert = el.find("inertial")
            old_mass, old_tensor = 0.0, None
            if inert is None:
                inert = etree.SubElement(el, "inertial")
            else:
                me = inert.find("mass")
                old_mass = float(me.get("value")) if me is not None else 0.0
                te = inert.find("inertia")
                if te is not None:
                    old_tensor = [
                        float(te.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
                    ]
            if link in inertia:
                tensor = [float(v) for v in inertia[link]]
                if len(tensor) != 6 or not np.all(np.isfinite(tensor)):
                    raise ParameterError(
                        f"link {link!r}: inertia must be 6 numbers (ixx, iyy, izz, ixy, ixz, "
                        f"iyz) [kg m^2], got {inertia[link]!r}"
                    )
            elif old_tensor is not None and old_mass > 0:
                tensor = [v * mass / old_mass for v in old_tensor]
            else:
                raise ParameterError(
                    f"link {link!r} has no inertia to scale; give inertia={{{link!r}: (ixx, "
                    "iyy, izz, ixy, ixz, iyz)}} [kg m^2]"
                )
            for child in list(inert):
                if child.tag in ("mass", "inertia") or (child.tag == "origin" and link in com):
                    inert.remove(child)
            if link in com:
                c = np.asarray(com[link], float).reshape(-1)
                if c.shape != (3,) or not np.all(np.isfinite(c)):
                    raise ParameterError(f"link {link!r}: com must be 3 numbers [m]")
                etree.SubElement(inert, "origin", xyz=" ".join(repr(float(v)) for v in c))
            etree.SubElement(inert, "mass", value=repr(mass))
            keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
            etree.SubElement(inert, "inertia", {k: repr(v) for k, v in zip(keys, tensor)})
        xml = etree.tostring(root, encoding="unicode")
        try:
            model = pin.buildModelFromXML(xml)
        except Exception as e:  # Pinocchio raises RuntimeError with C++ text
            raise ParameterError(f"the new inertias do not give a valid model: {e}") from e
        robot = dataclasses.replace(self.robot, model=model, xml=xml)
        o = self._options
        return self._assemble(
            robot,
            self.split,
            self.chains,
            o["flexion"],
            self.locked,
            self.inputs,
            self.palms,
            self.plugins,
            o,
        )

    # ------------------------------------------------------------------ sizes, names
    @property
    def n(self) -> int:
        """Independent coordinates of all fingers together."""
        return sum(f.n for f in self.fingers.values())

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Every finger's coordinates, fingers in order."""
        return tuple(c for f in self.fingers.values() for c in f.coordinate_names)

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
        out = np.concatenate(parts, axis=1)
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
        """Moment arms from one tendon radius on every revolute joint.

        A tendon that passes each revolute joint at radius ``rho`` changes length by
        ``rho * sum(dq_joint)``; by virtual work the generalised force on coordinate
        ``k`` per newton is ``rho * sum_j S[j, k]`` (``2 rho`` for a rolling joint's half
        angle). Out-of-plane (held) joints take no tendon force here.

        Args:
            moment_arm: ``rho`` [m], e.g. a plugin's ``r_finger``.

        Raises:
            ParameterError: ``moment_arm`` is not a positive number.
        """
        rho = float(moment_arm)
        if not (np.isfinite(rho) and rho > 0):
            raise ParameterError(f"moment_arm must be > 0 [m], got {moment_arm}")
        arms = {}
        for k, f in self.fingers.items():
            rows = [f.robot.movable_joints.index(j) for j in f.joints]
            arms[k] = Transmission(rho * f.S[rows].sum(axis=0))
        return HandTransmission(arms)

    def synergy_transmission(self, stiffness, closing_force: float) -> HandTransmission:
        """Moment arms derived from the synergy ratios, where the synergy is the free
        closure of a hand with linear springs.

        With springs ``E = K q`` the unloaded hand closes where ``r f = K q``; if it
        closes along the synergy, ``q = s sigma``, reaching ``sigma = 1`` at the tendon
        force ``closing_force`` ``F``, then ``r = K s / F`` [m].

        Args:
            stiffness: ``{finger: (n_f,)}`` [N m/rad] (or one number for every
                coordinate), the diagonal of ``K`` per finger.
            closing_force: ``F`` [N], > 0.

        Raises:
            ParameterError: Sizes do not match, values are not finite or ``F <= 0``, or
                a finger has no synergy ratio at all.
        """
        F = float(closing_force)
        if not (np.isfinite(F) and F > 0):
            raise ParameterError(f"closing_force must be > 0 [N], got {closing_force}")
        ratios = self.synergy_ratios()
        arms = {}
        for k, f in self.fingers.items():
            if isinstance(stiffness, Mapping):
                if k not in stiffness:
                    raise UnknownNameError("finger", k, stiffness, "stiffness needs every finger")
                kk = np.asarray(stiffness[k], float)
            else:
                kk = np.asarray(stiffness, float)
            kk = np.broadcast_to(kk, (f.n,)) if kk.ndim == 0 or kk.shape == (1,) else kk
            if kk.shape != (f.n,) or not np.all(np.isfinite(kk)):
                raise ParameterError(
                    f"finger {k!r}: stiffness must be {f.n} finite numbers [N m/rad] for "
                    f"{list(f.coordinate_names)}, got shape {kk.shape}"
                )
            if not np.any(ratios[k]):
                raise ParameterError(
                    f"finger {k!r} has no synergy ratio: its joints follow no synergy joint "
                    "and the roles give none (CouplingRoles(synergy={...}))"
                )
            arms[k] = Transmission(kk * ratios[k] / F)
        return HandTransmission(arms)

    def plugin_stiffness(self) -> dict[str, np.ndarray]:
        """``{finger: (n_f,)}`` coordinate stiffness [N m/rad] from the plugin's ``k_*``
        tags: ``sum_j k_j S[j, k]^2`` over the joints of each coordinate, the
        ``*_virtual_joint`` halves taking their twin's ``k`` (the plugin springs both).

        Raises:
            ParameterError: The file has no plugin block with stiffnesses.
        """
        k_joint = {j: v for p in self.plugins for j, v in p.stiffness.items()}
        if not k_joint:
            raise ParameterError("the file carries no plugin block with k_* stiffnesses")
        out = {}
        for name, f in self.fingers.items():
            names = f.robot.movable_joints
            K = np.zeros(f.n)
            for j in f.joints:
                row = f.S[names.index(j)]
                kj = k_joint.get(j)
                if kj is None:
                    m = self.split.rigid.get(j)
                    kj = k_joint.get(m.master) if m is not None else None
                if kj is None:
                    raise ParameterError(f"finger {name!r}: the plugin gives no k for {j!r}")
                K += kj * row**2
            out[name] = K
        return out
