"""Roles of couplings: which ``<mimic>`` tags are rigid constraints and which a synergy.

:class:`CouplingRoles` sorts a model's couplings (:meth:`CouplingRoles.resolve` ->
:class:`CouplingSplit`): the rigid ones become the :class:`~handmodel.Coupling`, the
synergy multipliers become per-coordinate synergy ratios.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..description.urdf import Mimic
from ..exceptions import CouplingError, UnknownNameError
from .coupling import Coupling, _as_mimic

# ---------------------------------------------------------------------- roles of couplings
#: Default rules that make a joint rigidly equal to a partner, by name: ``(pattern,
#: partner)`` with ``pattern`` a regular expression matched against the whole joint name
#: and ``partner`` its expansion (``re`` template). The second revolute half of a rolling
#: joint is called ``<joint>_mimic`` in the CentroEPiaggio SoftHand description and
#: ``<name>_virtual_joint`` beside ``<name>_joint`` in the qbhand and SoftHand-Plugin ones.
DEFAULT_RIGID_RULES: tuple[tuple[str, str], ...] = (
    (r"(.+)_mimic", r"\1"),
    (r"(.+)_virtual_joint", r"\1_joint"),
)
#: Default patterns (regular expressions, whole name) of synergy joints: virtual joints
#: that stand for the motor's reference posture, not for a body of the hand.
DEFAULT_SYNERGY_PATTERNS: tuple[str, ...] = (r".*synergy.*",)


@dataclass(frozen=True)
class CouplingRoles:
    """Which couplings of a hand are rigid constraints and which are the transmission.

    A ``<mimic>`` tag says ``q_joint = multiplier * q_master + offset``, but in published
    under-actuated hands it means one of two things:

    * a *rigid constraint*: the two revolute halves of a rolling joint are equal, a
      linkage makes one joint follow another. It is projected out
      (:class:`Coupling`);
    * a *synergy*: the joint follows a virtual synergy joint (the motor's reference
      posture). The real hand leaves that posture under contact, so it is not a
      constraint: the joint stays free, and the multiplier is kept as its *synergy
      ratio* (d q_joint / d sigma, [rad] per unit of the synergy), from which the tendon
      moment arms can be derived (:meth:`CouplingSplit.ratios`).

    Rules are applied in this order, the first that applies wins:

    1. ``rigid``: explicit rigid couplings ``{joint: master | (master, multiplier) |
       (master, multiplier, offset)}`` [rad];
    2. ``synergy``: explicit synergy ratios ``{joint: ratio | (synergy_joint, ratio) |
       (synergy_joint, ratio, offset)}`` for files whose coupling lives outside the
       ``<mimic>`` tags (a simulator plugin); ``ratio`` alone refers to the model's only
       synergy joint, or to none;
    3. ``rigid_rules``: name rules; a joint whose name matches a pattern is rigidly tied to
       the partner the template names, if the model has it. The multiplier comes from
       the ``<mimic>`` chain between them, or from the ratio of their synergy
       multipliers when both follow the same synergy joint, else 1;
    4. a remaining ``<mimic>`` whose chain ends on a synergy joint is a synergy;
    5. any other ``<mimic>`` is a rigid constraint, as the file says.

    Defaults suit SoftHand-style names: ``*_mimic`` and ``*_virtual_joint`` halves rigid,
    joints matching ``synergy`` are synergy joints.

    Attributes:
        rigid: Explicit rigid couplings.
        synergy: Explicit synergy ratios.
        rigid_rules: ``(pattern, partner_template)`` name rules.
        synergy_patterns: Regular expressions (whole name) of synergy joints.
        synergy_joints: Synergy joints named explicitly (added to the patterns' matches).
        use_mimic: Read the file's ``<mimic>`` tags at all.
    """

    rigid: Mapping[str, object] = field(default_factory=dict)
    synergy: Mapping[str, object] = field(default_factory=dict)
    rigid_rules: tuple[tuple[str, str], ...] = DEFAULT_RIGID_RULES
    synergy_patterns: tuple[str, ...] = DEFAULT_SYNERGY_PATTERNS
    synergy_joints: tuple[str, ...] = ()
    use_mimic: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.rigid, Mapping):
            raise CouplingError(
                f"rigid must be a mapping {{joint: (master, multiplier, offset)}}, got "
                f"{type(self.rigid).__name__}"
            )
        if not isinstance(self.synergy, Mapping):
            raise CouplingError(
                f"synergy must be a mapping {{joint: ratio}}, got {type(self.synergy).__name__}"
            )
        both = sorted(set(self.rigid) & set(self.synergy))
        if both:
            raise CouplingError(
                f"joint {both[0]!r} is declared both rigid and synergy; a coupling is either "
                "a constraint or the transmission: remove it from one of the two",
                joint=both[0],
            )
        rules = []
        for rule in self.rigid_rules:
            try:
                pattern, template = rule
                re.compile(pattern)
            except (TypeError, ValueError, re.error) as e:
                raise CouplingError(
                    f"rigid rule {rule!r} must be (regex, partner_template): {e}"
                ) from None
            rules.append((str(pattern), str(template)))
        pats = []
        for p in self.synergy_patterns:
            try:
                re.compile(p)
            except (TypeError, re.error) as e:
                raise CouplingError(
                    f"synergy pattern {p!r} is not a regular expression: {e}"
                ) from None
            pats.append(str(p))
        object.__setattr__(self, "rigid", dict(self.rigid))
        object.__setattr__(self, "synergy", dict(self.synergy))
        object.__setattr__(self, "rigid_rules", tuple(rules))
        object.__setattr__(self, "synergy_patterns", tuple(pats))
        object.__setattr__(self, "synergy_joints", tuple(self.synergy_joints))

    @classmethod
    def from_mapping(cls, data: Mapping[str, object]) -> CouplingRoles:
        """Roles from plain data, e.g. a model file's ``[couplings]`` table.

        Keys (all optional): ``rigid`` ``{joint: master | [master, multiplier] |
        [master, multiplier, offset]}``, ``synergy`` ``{joint: ratio | [synergy_joint,
        ratio] | [synergy_joint, ratio, offset]}``, ``rigid_rules`` ``[[pattern,
        template], ...]``, ``synergy_patterns`` ``[pattern, ...]``, ``synergy_joints``
        ``[joint, ...]``, ``use_mimic`` (bool).

        Raises:
            CouplingError: An unknown key, or a value of the wrong type.
        """
        if not isinstance(data, Mapping):
            raise CouplingError(f"couplings must be a table, got {type(data).__name__}")
        keys = ("rigid", "synergy", "rigid_rules", "synergy_patterns", "synergy_joints")
        _check_keys(data, keys)
        kw: dict[str, Any] = {}  # checked by __post_init__
        for key in ("rigid", "synergy"):
            if key in data:
                kw[key] = {
                    j: (tuple(v) if isinstance(v, list) else v) for j, v in _table(data, key)
                }
        kw.update({key: _list(data, key) for key in keys[2:] if key in data})
        if "use_mimic" in data:
            if not isinstance(data["use_mimic"], bool):
                raise CouplingError("couplings.use_mimic must be true or false")
            kw["use_mimic"] = data["use_mimic"]
        return cls(**kw)

    def to_mapping(self) -> dict[str, object]:
        """Plain data that :meth:`from_mapping` reads back (lists, not tuples)."""
        return {
            "rigid": {j: _plain(v) for j, v in self.rigid.items()},
            "synergy": {j: _plain(v) for j, v in self.synergy.items()},
            "rigid_rules": [list(r) for r in self.rigid_rules],
            "synergy_patterns": list(self.synergy_patterns),
            "synergy_joints": list(self.synergy_joints),
            "use_mimic": self.use_mimic,
        }

    @classmethod
    def constraints_only(cls) -> CouplingRoles:
        """Every ``<mimic>`` a rigid constraint, as a plain URDF reader would take it."""
        return cls(rigid_rules=(), synergy_patterns=())

    def resolve(self, joint_names: Sequence[str], mimics: Mapping[str, Mimic]) -> CouplingSplit:
        """Sort a model's couplings into rigid constraints and synergies.

        Args:
            joint_names: The model's movable joints, in order.
            mimics: ``{joint: Mimic}``, e.g. the URDF's ``<mimic>`` tags.

        Raises:
            UnknownNameError: An explicit entry names a joint the model does not have.
            CouplingError: An entry is malformed, a ratio is not finite, a rigid partner's
                synergy multiplier is zero, or a chain of mimics is cyclic.
        """
        names = tuple(joint_names)
        known = set(names)
        mimics = dict(mimics) if self.use_mimic else {}
        syn_joints = self._synergy_joint_names(names)
        _check_mimic_masters(mimics, names)

        def chain_root(j: str) -> tuple[str, float, float]:
            return _chain_root(j, mimics, syn_joints)

        rigid = self._explicit_rigid(names)
        synergy = {}
        for j, entry in self.synergy.items():
            if j not in known:
                raise UnknownNameError("joint", j, names, "a synergy ratio must name a joint")
            synergy[j] = _as_synergy(j, entry, syn_joints, names)
        self._add_implicit(names, mimics, syn_joints, rigid, synergy, chain_root)
        _check_rigid_cycles(rigid)
        for j, m in synergy.items():
            if not (np.isfinite(m.multiplier) and np.isfinite(m.offset)):
                raise CouplingError(f"the synergy ratio of {j!r} is not finite: {m}", joint=j)
        return CouplingSplit(names, rigid, synergy, tuple(syn_joints))

    def _add_implicit(self, names, mimics, syn_joints, rigid, synergy, chain_root) -> None:
        """Add the name rules' rigid ties, then the file's mimics, to ``rigid`` and
        ``synergy`` (in place) for the joints no explicit entry covers."""
        known = set(names)
        # name rules, then the file's mimics
        for j in names:
            if j in rigid or j in synergy or j in syn_joints:
                continue
            partner = self._rule_partner(j, known)
            if partner is not None:
                rigid[j] = self._rigid_by_name(j, partner, mimics, synergy, chain_root)
            elif j in mimics:
                root, a, b = chain_root(j)
                if root in syn_joints:
                    synergy[j] = Mimic(j, root, a, b)
                else:
                    rigid[j] = mimics[j]

    def _synergy_joint_names(self, names: tuple[str, ...]) -> list[str]:
        """The model's synergy joints: named explicitly, or matching a pattern."""
        for j in self.synergy_joints:
            if j not in names:
                raise UnknownNameError("joint", j, names, "synergy_joints must name model joints")
        return [
            j
            for j in names
            if j in self.synergy_joints or any(re.fullmatch(p, j) for p in self.synergy_patterns)
        ]

    def _explicit_rigid(self, names: tuple[str, ...]) -> dict[str, Mimic]:
        """The explicit rigid couplings, checked against the model's joints."""
        rigid: dict[str, Mimic] = {}
        for j, entry in self.rigid.items():
            if j not in names:
                raise UnknownNameError("joint", j, names, "a rigid coupling must name a joint")
            m = _as_mimic(j, entry)
            if m.master not in names:
                raise UnknownNameError(
                    "joint", m.master, names, f"the master of the rigid coupling of {j!r}"
                )
            if m.master == j:
                raise CouplingError(f"joint {j!r} cannot be rigidly coupled to itself", joint=j)
            rigid[j] = m
        return rigid

    def _rule_partner(self, joint: str, known) -> str | None:
        """The partner the first matching name rule gives ``joint``, if the model has it."""
        for pattern, template in self.rigid_rules:
            mt = re.fullmatch(pattern, joint)
            if mt is not None:
                cand = mt.expand(template)
                if cand in known and cand != joint:
                    return cand
        return None

    @staticmethod
    def _rigid_by_name(j, partner, mimics, synergy, chain_root) -> Mimic:
        def line(x: str) -> tuple[str, float, float]:
            return chain_root(x) if x in mimics else (x, 1.0, 0.0)

        (rj, aj, bj), (rp, ap, bp) = line(j), line(partner)
        if rj == partner:  # j follows partner through its own mimics
            return Mimic(j, partner, aj, bj)
        if j in mimics and partner in mimics and rj == rp:
            return _same_master(j, partner, rp, (aj, bj), (ap, bp))
        m = _same_synergy(j, partner, synergy)
        if m is not None:
            return m
        if j in mimics and rj != rp and mimics[j].master != partner:
            raise CouplingError(
                f"joint {j!r} is tied to {partner!r} by name, but its <mimic> makes it follow "
                f"{rj!r} while {partner!r} follows {rp!r}; give rigid={{{j!r}: ...}} "
                "explicitly, or drop the name rule (rigid_rules=())",
                joint=j,
            )
        return Mimic(j, partner, 1.0, 0.0)


@dataclass(frozen=True)
class CouplingSplit:
    """A model's couplings sorted by :meth:`CouplingRoles.resolve`.

    Attributes:
        joint_names: The model's movable joints, in order.
        rigid: ``{joint: Mimic}`` rigid constraints (projected out).
        synergy: ``{joint: Mimic}`` synergy relations, ``q_joint = ratio * sigma +
            offset`` with ``sigma`` the synergy joint (``master``; ``""`` when the model
            has no synergy joint) [rad].
        synergy_joints: The synergy joints of the model.
    """

    joint_names: tuple[str, ...]
    rigid: Mapping[str, Mimic]
    synergy: Mapping[str, Mimic]
    synergy_joints: tuple[str, ...]

    def coupling(self, locked: Mapping[str, float] | None = None) -> Coupling:
        """The rigid constraints as a :class:`Coupling` over every model joint.

        Joints with a synergy relation stay free; synergy joints and the ``locked``
        joints are held at their value [rad] (synergy joints at 0 unless given).

        Raises:
            CouplingError: The rigid constraints are cyclic or inconsistent.
        """
        values = {j: 0.0 for j in self.synergy_joints}
        values.update({k: float(v) for k, v in (locked or {}).items()})
        return Coupling.from_mimics(self.joint_names, self.rigid, locked=values)

    def ratios(self, coupling: Coupling) -> np.ndarray:
        """Synergy ratio of each independent coordinate of ``coupling`` [rad per unit].

        The derivative of the coordinate along the synergy, ``d q_k / d sigma``: read from
        the coordinate's own joint, or from a joint that follows it rigidly (divided by
        the rigid multiplier). Zero for coordinates with no synergy relation.

        Raises:
            CouplingError: The joints of one coordinate disagree on its ratio (the rigid
                and the synergy multipliers are inconsistent).
        """
        out = np.zeros(coupling.n)
        idx = {j: i for i, j in enumerate(coupling.joint_names)}
        for k, cname in enumerate(coupling.coordinate_names):
            values = []
            for j, m in self.synergy.items():
                i = idx.get(j)
                if i is None:
                    continue
                row = coupling.S[i]
                if abs(row[k]) > 1e-15 and np.count_nonzero(np.abs(row) > 1e-15) == 1:
                    values.append((j, m.multiplier / row[k]))
            if values:
                ref = values[0][1]
                for j, v in values[1:]:
                    if abs(v - ref) > 1e-9 * max(1.0, abs(ref)):
                        raise CouplingError(
                            f"coordinate {cname!r}: joint {values[0][0]!r} gives synergy ratio "
                            f"{ref:g} but {j!r} gives {v:g}; the rigid coupling and the synergy "
                            "multipliers disagree",
                            joint=j,
                        )
                out[k] = ref
        return out


def _chain_root(j: str, mimics, syn_joints) -> tuple[str, float, float]:
    """``(root, a, b)``: ``q_j = a q_root + b`` along ``j``'s chain of mimics, stopping at
    a synergy joint."""
    a, b, cur, seen = 1.0, 0.0, j, [j]
    while cur in mimics and cur not in syn_joints:
        m = mimics[cur]
        b, a = a * m.offset + b, a * m.multiplier
        cur = m.master
        if cur in seen:
            cycle = " -> ".join([*seen[seen.index(cur) :], cur])
            raise CouplingError(f"cyclic mimic chain: {cycle}", joint=j)
        seen.append(cur)
    return cur, a, b


def _same_master(j: str, partner: str, root: str, line_j, line_p) -> Mimic:
    """``j`` tied to ``partner`` when both follow ``root``: ``q_j = aj r + bj``, ``q_p =
    ap r + bp``."""
    (aj, bj), (ap, bp) = line_j, line_p
    if abs(ap) < 1e-15:
        raise CouplingError(
            f"joint {j!r} is tied to {partner!r} by name, but {partner!r} has "
            f"multiplier 0 on {root!r}, so the ratio between them is undefined; give "
            f"rigid={{{j!r}: ({partner!r}, multiplier)}} explicitly",
            joint=j,
        )
    a = aj / ap
    return Mimic(j, partner, a, bj - a * bp)


def _same_synergy(j: str, partner: str, synergy) -> Mimic | None:
    """``j`` tied to ``partner`` by the ratio of their multipliers on one synergy joint."""
    if j not in synergy or partner not in synergy:
        return None
    ms, mp = synergy[j], synergy[partner]
    if abs(mp.multiplier) > 1e-15 and ms.master == mp.master:
        a = ms.multiplier / mp.multiplier
        return Mimic(j, partner, a, ms.offset - a * mp.offset)
    return None


def _check_mimic_masters(mimics, names) -> None:
    for j, m in mimics.items():
        if m.master not in names:
            raise CouplingError(
                f"joint {j!r} mimics {m.master!r}, which is not a revolute joint of the "
                f"model; valid masters: {', '.join(n for n in names if n != j)}",
                joint=j,
            )


def _check_rigid_cycles(rigid) -> None:
    for j in rigid:
        seen, cur = [j], j
        while cur in rigid:
            cur = rigid[cur].master
            if cur in seen:
                cycle = " -> ".join([*seen[seen.index(cur) :], cur])
                raise CouplingError(f"cyclic rigid coupling: {cycle}", joint=j)
            seen.append(cur)


def _as_synergy(joint: str, entry, syn_joints: Sequence[str], names) -> Mimic:
    if isinstance(entry, Mimic):
        m = entry
    elif isinstance(entry, (int, float, np.floating, np.integer)) and not isinstance(entry, bool):
        master = syn_joints[0] if len(syn_joints) == 1 else ""
        m = Mimic(joint, master, float(entry), 0.0)
    else:
        m = _as_mimic(joint, entry)
    if m.master and m.master not in names:
        raise UnknownNameError("joint", m.master, names, f"the synergy joint of {joint!r}")
    if not (np.isfinite(m.multiplier) and np.isfinite(m.offset)):
        raise CouplingError(
            f"the synergy ratio of {joint!r} is not finite: {entry!r}", joint=joint
        )
    return Mimic(joint, m.master, float(m.multiplier), float(m.offset))


def _check_keys(data: Mapping[str, object], keys: tuple[str, ...]) -> None:
    unknown = sorted(set(data) - {*keys, "use_mimic"})
    if unknown:
        raise CouplingError(
            f"unknown couplings key {unknown[0]!r}; valid keys: {', '.join(keys)}, use_mimic"
        )


def _list(data: Mapping[str, object], key: str) -> tuple:
    value = data[key]
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise CouplingError(f"couplings.{key} must be a list, got {value!r}")
    return tuple(tuple(v) if isinstance(v, list) else v for v in value)


def _table(data: Mapping[str, object], key: str):
    value = data[key]
    if not isinstance(value, Mapping):
        raise CouplingError(f"couplings.{key} must be a table {{joint = ...}}, got {value!r}")
    return value.items()


def _plain(v):
    if isinstance(v, Mimic):
        return [v.master, v.multiplier, v.offset]
    if isinstance(v, tuple):
        return list(v)
    return v
