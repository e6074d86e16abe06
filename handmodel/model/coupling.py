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

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_batch
from ..description.urdf import Mimic, RobotDescription
from ..exceptions import CouplingError, FingerError, UnknownNameError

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

    if TYPE_CHECKING:  # the constructor takes what __post_init__ converts

        def __init__(
            self,
            joint_names: Sequence[str],
            coordinate_names: Sequence[str],
            S: ArrayLike,
            c: ArrayLike,
        ) -> None: ...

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
        ignore = set(ignore)
        locked = dict(locked or {})
        _check_held_followers(names, mimics, ignore, locked)
        active = _active_mimics(names, mimics, ignore, locked)
        roots = {j: _root(j, active) for j in names}
        all_roots = [j for j in names if roots[j][0] == j and j not in locked]
        coords = all_roots if coordinates is None else _chosen_roots(coordinates, all_roots)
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


def _active_mimics(
    names: tuple[str, ...],
    mimics: Mapping[str, Mimic],
    ignore: set[str],
    locked: Mapping[str, float],
) -> dict[str, Mimic]:
    """The mimics that are constraints (not ignored, not on a locked joint), checked.

    Raises:
        UnknownNameError: An ignored or locked joint is not a model joint.
        CouplingError: A mimic names a joint or master that is not a model joint.
    """
    known = set(names)
    for j in list(ignore) + list(locked):
        if j not in known:
            raise UnknownNameError("joint", j, names)
    active = {j: m for j, m in mimics.items() if j not in ignore and j not in locked}
    for j, m in active.items():
        _check_mimic(names, known, j, m)
    return active


def _check_held_followers(
    names: tuple[str, ...],
    mimics: Mapping[str, Mimic],
    ignore: set[str],
    locked: Mapping[str, float],
) -> None:
    """A held joint that mimics another must be held where its master puts it.

    URDF semantics: a ``<mimic>`` joint always follows its master. Holding the follower
    alone would break that, so it is refused unless its master (the root of its chain)
    is held too, at the value that gives the follower's.

    Raises:
        CouplingError: A held follower whose master is free or held elsewhere; the
            message gives the ``locked=`` entry that holds the master instead.
    """
    active = {j: m for j, m in mimics.items() if j not in ignore and j in set(names)}
    for j, value in locked.items():
        if j not in active or active[j].master not in set(names):
            continue
        root, a, b = _root(j, {k: m for k, m in active.items() if k not in locked or k == j})
        if root in locked:
            expected = a * float(locked[root]) + b
            if abs(expected - float(value)) <= 1e-9 * max(1.0, abs(expected)):
                continue
        fix = (
            f"locked={{{root!r}: {(float(value) - b) / a:.9g}}}"
            if abs(a) > 1e-15
            else f"drop {j!r} from locked="
        )
        raise CouplingError(
            f"joint {j!r} follows {root!r} through its <mimic> (q = {a:g} * {root} + {b:g}) "
            f"and cannot be held at {float(value):g} on its own; hold its master instead: "
            f"{fix}",
            joint=j,
        )


def _check_mimic(names: tuple[str, ...], known: set[str], j: str, m: Mimic) -> None:
    """Raise :class:`CouplingError` unless joint ``j`` and its master are model joints."""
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


def _root(j: str, active: Mapping[str, Mimic]) -> tuple[str, float, float]:
    """The root of ``j``'s mimic chain and ``q_j = a q_root + b`` as ``(root, a, b)``.

    Raises:
        CouplingError: The chain is cyclic.
    """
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


def _chosen_roots(coordinates: Sequence[str], roots: Sequence[str]) -> list[str]:
    """``coordinates``, each checked to be a root of the coupling."""
    coords = list(coordinates)
    for cname in coords:
        if cname not in roots:
            raise UnknownNameError(
                "coordinate",
                cname,
                roots,
                "a coordinate must be a joint no other joint's mimic makes it follow",
            )
    return coords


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


def coupling_for(
    robot: RobotDescription,
    joints: Sequence[str],
    *,
    coupling: Coupling | CouplingSpec | None = None,
    use_mimic: bool = True,
    ignore_mimic: Iterable[str] = (),
    locked: Mapping[str, float] | None = None,
) -> Coupling:
    """The coupling of a chain of joints over the whole model.

    The coordinates are the roots of the chain's joints; every other model joint is
    locked (at ``locked``, default 0 [rad]).

    Args:
        robot: The loaded description.
        joints: The chain's movable joints.
        coupling: A :class:`Coupling` over the model's movable joints, or a
            :data:`CouplingSpec` added to (and overriding) the URDF's ``<mimic>`` tags.
        use_mimic: Read the URDF's ``<mimic>`` tags as rigid couplings.
        ignore_mimic: Joints whose ``<mimic>`` is not a constraint.
        locked: ``{joint: angle}`` [rad] for model joints held fixed.

    Raises:
        FingerError: A given :class:`Coupling` is not over the model's movable joints.
        CouplingError: The coupling is inconsistent.
    """
    names = robot.movable_joints
    if isinstance(coupling, Coupling):
        if coupling.joint_names != names:
            raise FingerError(
                "the Coupling's joint_names must be the model's movable joints in order: "
                + ", ".join(names)
            )
        full = coupling
    else:
        base = robot.mimics if use_mimic else {}
        full = Coupling.from_spec(
            names, coupling or {}, base=base, ignore=ignore_mimic, locked=locked
        )
    # keep only the coordinates that move the chain
    idx = [names.index(j) for j in joints]
    used = [
        name for k, name in enumerate(full.coordinate_names) if np.any(np.abs(full.S[idx, k]) > 0)
    ]
    locked_values = dict(locked or {})
    return full.select(used, {k: locked_values.get(k, 0.0) for k in full.coordinate_names})
