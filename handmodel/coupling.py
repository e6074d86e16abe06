"""Constraint projection: the joint coupling ``q_full = S q + c``.

An under-actuated finger written in URDF has more joints than independent coordinates:
the two revolute halves of a rolling (CORE) joint are rigidly equal, a linkage makes one
joint follow another. :class:`Coupling` holds that map as an affine projection from the
independent (master) coordinates ``q`` to the full joint vector ``q_full`` of the
Pinocchio model, in Pinocchio's joint order::

    q_full = S q + c,      S = d q_full / d q   (n_full x n)

so that the reduced Jacobian and gravity follow from the full ones by the chain rule and
by virtual work: ``J_red = J_full S`` and ``g_red = S^T g_full``.

A coupling comes from ``<mimic>`` tags (chains flattened, multipliers and offsets
composed) or from an explicit mapping in Python, ``{joint: (master, multiplier,
offset)}``. Model joints that belong to no coordinate are locked at a fixed value.

Not every ``<mimic>`` is a constraint: in published under-actuated hands some tie the two
halves of a rolling joint (rigid), others make a joint follow a virtual synergy joint
(the motor's reference posture, which the hand leaves under contact).
:class:`CouplingRoles` sorts them (:meth:`CouplingRoles.resolve` ->
:class:`CouplingSplit`): the rigid ones become the :class:`Coupling`, the synergy
multipliers become per-coordinate synergy ratios.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ._arrays import as_batch
from .exceptions import CouplingError, UnknownNameError
from .urdf import Mimic

CouplingSpec = Mapping[str, "str | tuple[str, float] | tuple[str, float, float] | Mimic"]


@dataclass(frozen=True)
class Coupling:
    """Affine map ``q_full = S q + c`` from independent coordinates to model joints.

    Attributes:
        joint_names: Names of the full coordinates, in the model's (Pinocchio's) order.
        coordinate_names: Names of the independent coordinates, each the name of the
            master joint it is the angle of [rad].
        S: (n_full, n) selection/multiplier matrix [rad/rad].
        c: (n_full,) offsets [rad].
    """

    joint_names: tuple[str, ...]
    coordinate_names: tuple[str, ...]
    S: np.ndarray
    c: np.ndarray

    def __post_init__(self) -> None:
        S = np.array(self.S, dtype=float)
        c = np.array(self.c, dtype=float)
        nf, n = len(self.joint_names), len(self.coordinate_names)
        if S.shape != (nf, n):
            raise CouplingError(f"S must have shape ({nf}, {n}), got {S.shape}")
        if c.shape != (nf,):
            raise CouplingError(f"c must have shape ({nf},), got {c.shape}")
        if not (np.all(np.isfinite(S)) and np.all(np.isfinite(c))):
            raise CouplingError("the coupling holds a non-finite multiplier or offset")
        if len(set(self.coordinate_names)) != n:
            raise CouplingError(f"duplicate coordinate names in {self.coordinate_names}")
        if n and np.linalg.matrix_rank(S) < n:
            raise CouplingError(
                "the coordinates are not independent (S has rank "
                f"{np.linalg.matrix_rank(S)} < {n}); a coordinate moves no joint or two "
                "coordinates move the same joints alike"
            )
        S.setflags(write=False)
        c.setflags(write=False)
        object.__setattr__(self, "S", S)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(self, "coordinate_names", tuple(self.coordinate_names))

    @property
    def n(self) -> int:
        """Number of independent coordinates."""
        return len(self.coordinate_names)

    @property
    def n_full(self) -> int:
        """Number of model joints."""
        return len(self.joint_names)

    def full(self, q) -> np.ndarray:
        """Full joint vector(s) ``S q + c`` [rad]; q (n,) -> (n_full,), (N, n) -> (N, n_full)."""
        arr, single = as_batch(q, self.n, "q")
        out = arr @ self.S.T + self.c
        return out[0] if single else out

    def independent(self, q_full) -> np.ndarray:
        """Least-squares inverse of :meth:`full`: the coordinates that best explain q_full."""
        arr, single = as_batch(q_full, self.n_full, "q_full")
        q, *_ = np.linalg.lstsq(self.S, (arr - self.c).T, rcond=None)
        return q.T[0] if single else q.T

    def residual(self, q_full) -> np.ndarray:
        """How far q_full is from satisfying the coupling [rad] (max abs per sample)."""
        arr, single = as_batch(q_full, self.n_full, "q_full")
        q = self.independent(arr)
        res = np.abs(q @ self.S.T + self.c - arr).max(axis=1)
        return res[0] if single else res

    def index(self, coordinate: str) -> int:
        """Column of ``coordinate`` in ``S``."""
        try:
            return self.coordinate_names.index(coordinate)
        except ValueError:
            raise UnknownNameError("coordinate", coordinate, self.coordinate_names) from None

    def select(self, coordinates: Sequence[str], locked: Mapping[str, float] | None = None):
        """A coupling over a subset of the coordinates, the others locked.

        Args:
            coordinates: Coordinates kept, in the order wanted.
            locked: Values [rad] of the dropped coordinates (default 0).
        """
        locked = dict(locked or {})
        keep = [self.index(c) for c in coordinates]
        c = self.c.copy()
        for j, name in enumerate(self.coordinate_names):
            if name not in coordinates:
                c += self.S[:, j] * float(locked.get(name, 0.0))
        return Coupling(self.joint_names, tuple(coordinates), self.S[:, keep], c)

    @classmethod
    def identity(cls, joint_names: Sequence[str]) -> Coupling:
        """Every joint an independent coordinate."""
        names = tuple(joint_names)
        return cls(names, names, np.eye(len(names)), np.zeros(len(names)))

    @classmethod
    def from_mimics(
        cls,
        joint_names: Sequence[str],
        mimics: Mapping[str, Mimic],
        *,
        ignore: Iterable[str] = (),
        locked: Mapping[str, float] | None = None,
        coordinates: Sequence[str] | None = None,
    ) -> Coupling:
        """Build the coupling from mimic relations, flattening chains.

        A joint that mimics a joint that mimics another is expressed in terms of the
        root of the chain: ``q_j = a_j (a_m q_r + b_m) + b_j``.

        Args:
            joint_names: The model's joints, in order.
            mimics: ``{joint: Mimic}``, e.g. from the URDF's ``<mimic>`` tags.
            ignore: Joints whose mimic is *not* a constraint (it becomes an independent
                coordinate), e.g. a joint coupled to a synergy only through the motor.
            locked: ``{joint: value}`` for joints held fixed [rad]; their followers
                follow the locked value.
            coordinates: Keep only these roots as coordinates (others locked at
                ``locked`` or 0). Default: every root, in model order.

        Raises:
            CouplingError: A mimic names an unknown joint, or a chain is cyclic.
        """
        names = tuple(joint_names)
        known = set(names)
        ignore = set(ignore)
        locked = dict(locked or {})
        for j in list(ignore) + list(locked):
            if j not in known:
                raise UnknownNameError("joint", j, names)
        active = {j: m for j, m in mimics.items() if j not in ignore and j not in locked}
        for j, m in active.items():
            if j not in known:
                raise CouplingError(
                    f"the coupling names joint {j!r}, which is not a revolute joint of the "
                    f"model; joints: {', '.join(names)}",
                    joint=j,
                )
            if m.master not in known:
                raise CouplingError(
                    f"joint {j!r} mimics {m.master!r}, which is not a revolute joint of the "
                    f"model; valid masters: {', '.join(n for n in names if n != j)}",
                    joint=j,
                )

        def resolve(j: str) -> tuple[str, float, float]:
            path = [j]
            a, b = 1.0, 0.0
            cur = j
            while cur in active:
                m = active[cur]
                # q_cur = m.mult * q_master + m.off;  q_j = a q_cur + b
                b = a * m.offset + b
                a = a * m.multiplier
                cur = m.master
                if cur in path:
                    cycle = " -> ".join([*path[path.index(cur) :], cur])
                    raise CouplingError(f"cyclic mimic chain: {cycle}", joint=j)
                path.append(cur)
            return cur, a, b

        roots = {j: resolve(j) for j in names}
        all_roots = [j for j in names if roots[j][0] == j and j not in locked]
        if coordinates is None:
            coords = all_roots
        else:
            coords = list(coordinates)
            for cname in coords:
                if cname not in all_roots:
                    raise UnknownNameError(
                        "coordinate",
                        cname,
                        all_roots,
                        "a coordinate must be a joint no other joint's mimic makes it follow",
                    )
        col = {cname: k for k, cname in enumerate(coords)}
        S = np.zeros((len(names), len(coords)))
        c = np.zeros(len(names))
        for i, j in enumerate(names):
            root, a, b = roots[j]
            if root in col:
                S[i, col[root]] = a
                c[i] = b
            else:
                c[i] = a * float(locked.get(root, 0.0)) + b
        return cls(names, tuple(coords), S, c)

    @classmethod
    def from_spec(
        cls,
        joint_names: Sequence[str],
        spec: CouplingSpec,
        *,
        base: Mapping[str, Mimic] | None = None,
        **kwargs,
    ) -> Coupling:
        """Build a coupling from a Python mapping, optionally on top of URDF mimics.

        Args:
            joint_names: The model's joints, in order.
            spec: ``{joint: master}``, ``{joint: (master, multiplier)}`` or
                ``{joint: (master, multiplier, offset)}``: ``q_joint = multiplier *
                q_master + offset`` [rad]. Entries replace mimics of the same joint.
            base: Mimic relations to start from (e.g. the URDF's); default none.
            **kwargs: Passed to :meth:`from_mimics` (``ignore``, ``locked``, ...).

        Raises:
            CouplingError: An entry is malformed, names an unknown joint, or a chain is
                cyclic.
        """
        mimics = dict(base or {})
        for joint, entry in spec.items():
            mimics[joint] = _as_mimic(joint, entry)
        return cls.from_mimics(joint_names, mimics, **kwargs)


def _as_mimic(joint: str, entry) -> Mimic:
    if isinstance(entry, Mimic):
        return entry
    if isinstance(entry, str):
        return Mimic(joint, entry)
    try:
        master, *rest = entry
        mult = float(rest[0]) if len(rest) > 0 else 1.0
        off = float(rest[1]) if len(rest) > 1 else 0.0
        if len(rest) > 2 or not isinstance(master, str):
            raise ValueError
    except (TypeError, ValueError):
        raise CouplingError(
            f"coupling entry for {joint!r} must be 'master', (master, multiplier) or "
            f"(master, multiplier, offset); got {entry!r}",
            joint=joint,
        ) from None
    return Mimic(joint, master, mult, off)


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
        unknown = sorted(set(data) - {*keys, "use_mimic"})
        if unknown:
            raise CouplingError(
                f"unknown couplings key {unknown[0]!r}; valid keys: {', '.join(keys)}, use_mimic"
            )
        kw: dict[str, object] = {}
        for key in ("rigid", "synergy"):
            if key in data:
                kw[key] = {
                    j: (tuple(v) if isinstance(v, list) else v) for j, v in _table(data, key)
                }
        for key in ("rigid_rules", "synergy_patterns", "synergy_joints"):
            if key in data:
                value = data[key]
                if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
                    raise CouplingError(f"couplings.{key} must be a list, got {value!r}")
                kw[key] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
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
        for j in self.synergy_joints:
            if j not in known:
                raise UnknownNameError("joint", j, names, "synergy_joints must name model joints")
        syn_joints = [
            j
            for j in names
            if j in self.synergy_joints or any(re.fullmatch(p, j) for p in self.synergy_patterns)
        ]

        def chain_root(j: str) -> tuple[str, float, float]:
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

        for j, m in mimics.items():
            if m.master not in known:
                raise CouplingError(
                    f"joint {j!r} mimics {m.master!r}, which is not a revolute joint of the "
                    f"model; valid masters: {', '.join(n for n in names if n != j)}",
                    joint=j,
                )

        rigid: dict[str, Mimic] = {}
        synergy: dict[str, Mimic] = {}
        for j, entry in self.rigid.items():
            if j not in known:
                raise UnknownNameError("joint", j, names, "a rigid coupling must name a joint")
            m = _as_mimic(j, entry)
            if m.master not in known:
                raise UnknownNameError(
                    "joint", m.master, names, f"the master of the rigid coupling of {j!r}"
                )
            if m.master == j:
                raise CouplingError(f"joint {j!r} cannot be rigidly coupled to itself", joint=j)
            rigid[j] = m
        for j, entry in self.synergy.items():
            if j not in known:
                raise UnknownNameError("joint", j, names, "a synergy ratio must name a joint")
            synergy[j] = _as_synergy(j, entry, syn_joints, names)

        # name rules, then the file's mimics
        for j in names:
            if j in rigid or j in synergy or j in syn_joints:
                continue
            partner = None
            for pattern, template in self.rigid_rules:
                mt = re.fullmatch(pattern, j)
                if mt is not None:
                    cand = mt.expand(template)
                    if cand in known and cand != j:
                        partner = cand
                        break
            if partner is not None:
                rigid[j] = self._rigid_by_name(j, partner, mimics, synergy, chain_root)
                continue
            if j in mimics:
                root, a, b = chain_root(j)
                if root in syn_joints:
                    synergy[j] = Mimic(j, root, a, b)
                else:
                    rigid[j] = mimics[j]
        for j in rigid:
            seen, cur = [j], j
            while cur in rigid:
                cur = rigid[cur].master
                if cur in seen:
                    cycle = " -> ".join([*seen[seen.index(cur) :], cur])
                    raise CouplingError(f"cyclic rigid coupling: {cycle}", joint=j)
                seen.append(cur)
        for j, m in synergy.items():
            if not (np.isfinite(m.multiplier) and np.isfinite(m.offset)):
                raise CouplingError(f"the synergy ratio of {j!r} is not finite: {m}", joint=j)
        return CouplingSplit(names, rigid, synergy, tuple(syn_joints))

    @staticmethod
    def _rigid_by_name(j, partner, mimics, synergy, chain_root) -> Mimic:
        rj, aj, bj = chain_root(j) if j in mimics else (j, 1.0, 0.0)
        rp, ap, bp = chain_root(partner) if partner in mimics else (partner, 1.0, 0.0)
        if rj == partner:  # j follows partner through its own mimics
            return Mimic(j, partner, aj, bj)
        if j in mimics and partner in mimics and rj == rp:
            # both follow the same master: q_j = aj r + bj, q_p = ap r + bp
            if abs(ap) < 1e-15:
                raise CouplingError(
                    f"joint {j!r} is tied to {partner!r} by name, but {partner!r} has "
                    f"multiplier 0 on {rp!r}, so the ratio between them is undefined; give "
                    f"rigid={{{j!r}: ({partner!r}, multiplier)}} explicitly",
                    joint=j,
                )
            a = aj / ap
            return Mimic(j, partner, a, bj - a * bp)
        if partner in synergy and j in synergy:
            ms, mp = synergy[j], synergy[partner]
            if abs(mp.multiplier) > 1e-15 and ms.master == mp.master:
                a = ms.multiplier / mp.multiplier
                return Mimic(j, partner, a, ms.offset - a * mp.offset)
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
