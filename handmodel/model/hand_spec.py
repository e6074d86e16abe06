"""What a hand is built from beyond its URDF (:class:`HandSpec`), and its layout.

A :class:`HandSpec` is a frozen value: the coupling roles, the held and input joints
[rad], the palm, and per-finger contacts, tips and phalanges. :meth:`HandSpec.resolve`
lays it out on a loaded description (:class:`HandLayout`): the couplings sorted, the
fingers found as the serial chains that leave the palm (:mod:`handmodel.description.tree`),
their flexion joints, and the value every held joint takes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..description import urdf as _urdf
from ..description.tree import find_fingers, finger_names, flexion_joints
from ..exceptions import CouplingError, FingerError, UnknownNameError
from ._linkages import split_linkages
from .coupling import Coupling
from .plugins import SynergyPlugin, read_synergy_plugins
from .roles import CouplingRoles, CouplingSplit


# ---------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class HandSpec:
    """What a hand is built from beyond its URDF (see :meth:`Hand.from_urdf`).

    Attributes:
        roles: Which couplings are rigid constraints and which the synergy; a mapping
            ``{joint: (master, multiplier, offset)}`` is taken as rigid couplings added to
            the default roles. When the file carries a synergy plugin block and the
            roles give no synergy ratios, the plugin's ``synS_*`` ratios are used.
        locked: ``{joint: value}`` [rad] for held joints (synergy joints default to 0;
            a joint following a synergy follows its held value; others 0).
        inputs: ``{joint: value}`` [rad] of the joints the caller drives (a sequence of
            names is read as every value 0).
        palm: Keep only the fingers leaving this link (a file with two hands).
        contacts: ``{finger: {link: (point, direction)}}`` non-default contacts.
        tips: ``{finger: link name or (3,) point [m] in the distal link frame}``, or one
            value for every finger.
        phalanges: ``{finger: [links]}`` to choose a finger's phalanges.
        closing: ``{finger: +1 | -1}``, the side a finger closes toward (default:
            decided from the file, :mod:`handmodel.model.closing`).

    Raises:
        CouplingError: ``roles`` is neither a :class:`CouplingRoles` nor a mapping.
    """

    roles: CouplingRoles = field(default_factory=CouplingRoles)
    locked: Mapping[str, float] = field(default_factory=dict)
    inputs: Mapping[str, float] = field(default_factory=dict)
    palm: str | None = None
    contacts: Mapping[str, Mapping[str, object]] = field(default_factory=dict)
    tips: object = None
    phalanges: Mapping[str, Sequence[str]] = field(default_factory=dict)
    closing: Mapping[str, int] = field(default_factory=dict)

    if TYPE_CHECKING:  # the constructor takes what __post_init__ converts (None: default)

        def __init__(
            self,
            roles: CouplingRoles | Mapping[str, object] | None = None,
            locked: Mapping[str, float] | None = None,
            inputs: Sequence[str] | Mapping[str, float] = (),
            palm: str | None = None,
            contacts: Mapping[str, Mapping[str, object]] | None = None,
            tips: object = None,
            phalanges: Mapping[str, Sequence[str]] | None = None,
            closing: Mapping[str, int] | None = None,
        ) -> None: ...

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "roles", _as_roles(self.roles))
        set_(self, "locked", {str(k): float(v) for k, v in (self.locked or {}).items()})
        set_(self, "inputs", _input_values(self.inputs))
        set_(self, "contacts", dict(self.contacts or {}))
        set_(self, "tips", _tips(self.tips))
        set_(self, "phalanges", dict(self.phalanges or {}))
        set_(self, "closing", dict(self.closing or {}))

    def resolve(self, robot: _urdf.RobotDescription) -> HandLayout:
        """Lay the spec out on a description: roles, fingers, held joints.

        Raises:
            URDFError: A synergy plugin block holds a non-number.
            CouplingError, UnknownNameError: The roles are inconsistent with the model,
                or ``locked``/``inputs`` name unknown joints or the same joint.
            FingerError: No finger found, or the named palm has none.
        """
        names = robot.movable_joints
        plugins = read_synergy_plugins(robot)
        roles = _with_plugin_ratios(self.roles, plugins)
        split = roles.resolve(names, robot.mimics)
        _check_held_names(self.locked, self.inputs, names)
        _check_held_followers(split, self.locked, self.inputs)
        palms, found, above = _finger_chains(robot, split, self.palm)
        found, linkages = split_linkages(robot, found, split.rigid)
        reasons: dict[str, str] = {}
        for j in above:
            reasons[j] = "above the palm: it moves several fingers"
        for j in split.synergy_joints:
            reasons[j] = "synergy joint: the motor's reference posture, not a body"
        for j in self.locked:
            reasons[j] = "held by the caller (locked=)"
        preheld = set(reasons) | set(self.inputs)
        q0 = _held_configuration(split, self.locked, self.inputs)
        chains, flexion, held = _flexion(robot, found, q0, preheld, split, reasons)
        held.update(above)
        held.update(split.synergy_joints)
        free = set(self.locked) | set(self.inputs)
        # held joints that follow a synergy joint follow its held (or input) value
        followers = {
            j: m
            for j, m in split.synergy.items()
            if j in held and j not in free and m.master in split.synergy_joints
        }
        for j, m in followers.items():
            reasons[j] = f"follows the synergy joint {m.master!r}, which is held"
        locked = {
            j: self.locked.get(j, 0.0)
            for j in names
            if j not in self.inputs and (j in self.locked or j in held) and j not in split.rigid
        }
        return HandLayout(
            roles,
            split,
            plugins,
            tuple(palms),
            chains,
            flexion,
            locked,
            followers,
            reasons,
            linkages,
        )


def _held_configuration(split: CouplingSplit, locked, inputs) -> np.ndarray:
    """The model's joint vector [rad] where the held joints are: the caller's values,
    synergy joints at theirs (default 0), every joint that follows a synergy joint where
    it puts it, the rigid followers where their masters put them, the rest at 0."""
    values = {j: 0.0 for j in split.synergy_joints}
    values.update(locked)
    values.update(inputs)
    for j, m in split.synergy.items():
        if j not in values and m.master in values:
            values[j] = m.multiplier * values[m.master] + m.offset
    values = {j: v for j, v in values.items() if j not in split.rigid}
    cp = Coupling.from_mimics(split.joint_names, split.rigid, locked=values)
    return cp.c.copy()


def _check_held_followers(split: CouplingSplit, locked, inputs) -> None:
    """A rigid follower cannot be held or driven on its own (URDF: a mimic joint always
    follows its master).

    Raises:
        CouplingError: ``locked=`` or ``inputs=`` names a rigid follower; the message
            names its master and the entry that holds it instead.
    """
    for key, given in (("locked", locked), ("inputs", inputs)):
        for j in given:
            if j in split.rigid:
                m = split.rigid[j]
                value = (given[j] - m.offset) / m.multiplier if m.multiplier else 0.0
                raise CouplingError(
                    f"joint {j!r} follows {m.master!r} ({m.multiplier:g} * {m.master} + "
                    f"{m.offset:g}, a rigid coupling) and cannot be held on its own; "
                    f"hold its master instead: {key}={{{m.master!r}: {value:.9g}}}",
                    joint=j,
                )


def _input_values(inputs) -> dict[str, float]:
    """``{joint: value}`` [rad] from a mapping, or every value 0 for a sequence of names."""
    if isinstance(inputs, Mapping):
        return {str(k): float(v) for k, v in inputs.items()}
    return {str(k): 0.0 for k in inputs or ()}


def _tips(tips):
    """``{finger: tip}`` as a dict, or one tip for every finger (an array as a tuple)."""
    if isinstance(tips, Mapping) or tips is None:
        return dict(tips or {})
    if isinstance(tips, np.ndarray):
        return tuple(float(x) for x in tips.reshape(-1))
    return tips


def _with_plugin_ratios(roles: CouplingRoles, plugins) -> CouplingRoles:
    """The roles, with a plugin's ``synS_*`` ratios when they give no synergy ratio."""
    if not plugins or roles.synergy:
        return roles
    ratios = {j: v for p in plugins for j, v in p.ratios.items() if j not in roles.rigid}
    return dataclasses.replace(roles, synergy=ratios)


def _flexion(robot, found, q0, preheld, split: CouplingSplit, reasons: dict[str, str]):
    """``({finger: chain}, {finger: flexion joints}, held joints)`` from the chains, the
    axes judged at the held configuration ``q0``; ``reasons`` gets why each chain joint
    that is not a flexion joint is held."""
    chains: dict[str, tuple[str, ...]] = {}
    flexion: dict[str, tuple[str, ...]] = {}
    held: set[str] = set()
    for (_p, chain), label in zip(found, finger_names([chain for _, chain in found], robot)):
        chains[label] = tuple(chain)
        fixed = set(preheld)
        for j in chain:
            m = split.rigid.get(j)
            root = _rigid_root(j, split.rigid)
            if m is not None and root in preheld:
                fixed.add(j)
                reasons[j] = f"follows {m.master!r} (<mimic>), which is held"
        flex, why = flexion_joints(robot, chain, q0, fixed)
        # a rigid follower of a held joint is held with it
        for j in chain:
            m = split.rigid.get(j)
            if m is not None and j in flex and _rigid_root(j, split.rigid) in why:
                flex.remove(j)
                reasons[j] = f"follows {m.master!r} (<mimic>), which is held"
        reasons.update(why)
        flexion[label] = tuple(flex)
        held.update(j for j in chain if j not in flex)
    return chains, flexion, held


def _rigid_root(j: str, rigid) -> str:
    seen = {j}
    while j in rigid:
        j = rigid[j].master
        if j in seen:
            break
        seen.add(j)
    return j


def _as_roles(couplings) -> CouplingRoles:
    if couplings is None:
        return CouplingRoles()
    if isinstance(couplings, CouplingRoles):
        return couplings
    if isinstance(couplings, Mapping):
        return CouplingRoles(rigid=couplings)
    raise CouplingError(
        "couplings must be a CouplingRoles or a mapping {joint: (master, multiplier, "
        f"offset)}}, got {type(couplings).__name__}"
    )


def _check_held_names(locked, inputs, names) -> None:
    for j in [*locked, *inputs]:
        if j not in names:
            raise UnknownNameError(
                "joint", j, names, "locked= and inputs= must name revolute joints"
            )
    both = sorted(set(locked) & set(inputs))
    if both:
        raise CouplingError(
            f"joint {both[0]!r} is both locked and an input; choose one", joint=both[0]
        )


def _finger_chains(robot, split: CouplingSplit, palm: str | None):
    """Palms, ``[(palm, chain)]`` of the fingers (kept to ``palm`` if given) and the
    movable joints above the palms."""
    palms, found, above = find_fingers(robot, split.synergy_joints)
    if palm is not None:
        if palm not in robot.urdf.link_map:
            raise UnknownNameError("link", palm, robot.urdf.link_map, "palm must name a link")
        if palm not in palms:
            raise FingerError(
                f"no finger leaves link {palm!r}; fingers leave: {', '.join(palms)}", link=palm
            )
        found = [(p, chain) for p, chain in found if p == palm]
        palms = [palm]
    if not found:
        raise FingerError(
            "no finger found: the model has no serial chain of revolute joints leaving "
            "a palm; load a single finger with Finger.from_urdf"
        )
    return palms, found, above


@dataclass(frozen=True)
class HandLayout:
    """A :class:`HandSpec` laid out on a description (:meth:`HandSpec.resolve`).

    Attributes:
        roles: The roles used (the spec's, with a plugin's synergy ratios filled in).
        split: The couplings sorted by the roles.
        plugins: Synergy plugin blocks read from the file.
        palms: The links the fingers leave.
        chains: ``{finger: joints}``, the whole chain of each finger, base to tip.
        flexion: ``{finger: joints}``, the distal joints that flex about parallel axes.
        locked: ``{joint: value}`` [rad] of every held joint that is not an input,
            followers of a synergy not yet placed (see :attr:`followers`).
        followers: ``{joint: Mimic}`` held joints that follow a synergy joint's value.
        reasons: ``{joint: reason}``, why each held joint is held.
        linkages: ``{link: joint}`` of the passive bars of a closed-chain linkage,
            which are not fingers (:mod:`handmodel.model._linkages`).
    """

    roles: CouplingRoles
    split: CouplingSplit
    plugins: tuple[SynergyPlugin, ...]
    palms: tuple[str, ...]
    chains: Mapping[str, tuple[str, ...]]
    flexion: Mapping[str, tuple[str, ...]]
    locked: Mapping[str, float]
    followers: Mapping[str, _urdf.Mimic]
    reasons: Mapping[str, str] = field(default_factory=dict)
    linkages: Mapping[str, str] = field(default_factory=dict)

    def owner(self, robot: _urdf.RobotDescription, link: str) -> str | None:
        """The finger whose chain moves ``link`` (the first movable joint above it), or
        ``None`` (no such link, or a link no finger moves)."""
        if link not in robot.urdf.link_map:
            return None
        joint = robot.parent_joint(link)
        while joint is not None and joint.type not in _urdf.MOVABLE_TYPES:
            joint = robot.parent_joint(joint.parent)
        if joint is None:
            return None
        return next((k for k, c in self.chains.items() if joint.name in c), None)
