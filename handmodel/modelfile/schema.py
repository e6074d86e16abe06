"""Model files: what a URDF cannot say about a finger, in TOML.

A model file names the URDF and holds the contacts, the tendon transmission, the elastic
parameters, the motor constant and, optionally, an explicit coupling and locked joints.
Every quantity is in SI units (m, N, rad, A, N/m, N/A). Paths are relative to the model
file. Example (the bundled ``urdf/softhand_finger.toml``)::

    [model]
    urdf = "softhand_finger.urdf"      # relative to this file
    name = "softhand_finger"
    gravity = [0.0, 0.0, -9.81]        # [m/s^2] in the base frame, used when a log
                                       # has no base IMU
    # phalanges = ["...", ...]         # optional, base to tip
    # tip = "softhand_finger_tip"      # optional: a link, or [x, y, z] [m]
    # package_dirs = ["meshes"]        # optional, for package:// meshes
    # ignore_mimic = ["joint"]         # optional

    [transmission]
    r = [0.008, 0.008, 0.008]          # [m] generalised force per newton of tendon

    [motor]
    alpha = 20.0                       # [N/A] tendon force per ampere
    offset = 0.0                       # [A] current at zero force

    [elastic]
    type = "softhand_ligament"         # or "linear_spring" (k [N m/rad], q0 [rad])
    k = [230.0, 340.0, 260.0]          # [N/m]
    P = [0.72, 0.51, 0.65]             # [-]
    R = [0.008, 0.008, 0.008]          # [m]
    beta = [0.5236, 0.5236, 0.5236]    # [rad]
    ks = 80.0                          # [1/rad]

    [contacts.softhand_finger_distal_link]   # optional, per phalanx (link frame)
    point = [0.0045, 0.0, 0.0]         # [m]
    direction = [0.0, 0.0, 1.0]

    [coupling]                         # optional: joint = [master, multiplier, offset]
    # some_joint = ["master_joint", 1.0, 0.0]

    [locked]                           # optional: joint = angle [rad]
    # wrist = 0.0

A *whole hand* (:class:`~handmodel.model.hand.Hand`) is described by the same ``[model]`` table
(``urdf``, ``package_dirs``, ``gravity``) plus a ``[hand]`` table; :meth:`ModelFile.hand`
builds it. Example (``urdf/soft_hand.toml``)::

    [model]
    urdf = "../../shared/hands/soft_hand_description/soft_hand.urdf"
    package_dirs = ["../../shared/hands"]  # package:// meshes (fingertips from geometry)

    [hand]                             # present (even empty): the file describes a hand
    # palm = "soft_hand_palm_link"     # optional: keep the fingers leaving this link
    # inputs = ["joint"]               # optional: joints driven per posture, or a
                                       # [hand.inputs] table joint = angle [rad]
    # tips = [0.02, 0.0, 0.0]          # optional: every distal phalanx's tip [m], or a
                                       # [hand.tips] table finger = link | [x, y, z]
    # [hand.phalanges]                 # optional: finger = [links]

    [roles]                            # optional: which couplings are rigid, which the
                                       # synergy (CouplingRoles.from_mapping); default:
                                       # *_mimic, *_virtual_joint rigid to their twin,
                                       # joints matching "synergy" are synergy joints
    synergy_patterns = [".*synergy.*"]
    # rigid_rules = [['(.+)_mimic', '\\1']]  # TOML literal strings: no escapes
    # [roles.rigid]    joint = ["master", multiplier, offset]
    # [roles.synergy]  joint = ratio     (or ["synergy_joint", ratio, offset])

    [masses]                           # optional: link = mass [kg], replacing the URDF's
    soft_hand_index_distal_link = 0.010
    # [com]      link = [x, y, z]      [m], link frame (default: the URDF's)
    # [inertia]  link = [ixx, iyy, izz, ixy, ixz, iyz]  [kg m^2] about the centre of mass
    #            (default: the URDF's tensor scaled by new mass / old mass)

``[locked]`` (joint = angle [rad], synergy joints included), ``[coupling]`` (rigid
couplings added to ``[roles]``) and ``[contacts.<link>]`` (each link assigned to the
finger it belongs to) apply to hands too. ``[roles]`` also applies to a single finger.
``[masses]``, ``[com]`` and ``[inertia]`` need a ``[hand]`` table: a single-finger URDF
with an empty ``[hand]`` table is a one-finger hand, whose finger
``ModelFile.hand().fingers`` holds.

A *parameters file* (written by ``handmodel calibrate``) holds an ``[elastic]`` table of
the same form and a ``[calibration]`` table describing the fit; :func:`load_params`
reads it and :meth:`ModelFile.with_elastic` applies it.

Reading TOML uses :mod:`tomllib` (Python >= 3.11) or the ``tomli`` package (3.10);
writing uses the small writer here (flat tables of numbers, strings, booleans and lists).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import HandModelError, ModelFileError
from .toml import _toml_loads, toml_dumps, write_text_atomic

ELASTIC_TYPES = ("softhand_ligament", "linear_spring")
_MODEL_KEYS = {"urdf", "name", "gravity", "phalanges", "tip", "package_dirs", "ignore_mimic"}
_TOP_KEYS = {
    "model",
    "transmission",
    "motor",
    "elastic",
    "contacts",
    "coupling",
    "locked",
    "hand",
    "roles",
    "masses",
    "com",
    "inertia",
}
_HAND_KEYS = ("palm", "inputs", "tips", "phalanges")


# ---------------------------------------------------------------------- validation helpers
def _floats(value, where: str, size: int | None = None) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ModelFileError(
            f"{where} must be a number or a list of numbers, got {value!r}"
        ) from None
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ModelFileError(f"{where} must be a flat list of finite numbers, got {value!r}")
    if size is not None and len(arr) not in (1, size):
        raise ModelFileError(f"{where} must have 1 or {size} values, got {len(arr)}")
    return tuple(float(x) for x in arr)


def _table(doc: Mapping, key: str, where: str) -> dict:
    v = doc.get(key, {})
    if not isinstance(v, Mapping):
        raise ModelFileError(f"{where}: [{key}] must be a table, got {v!r}")
    return dict(v)


def _elastic_from_table(tab: Mapping, where: str) -> dict:
    kind = tab.get("type", "softhand_ligament")
    if kind not in ELASTIC_TYPES:
        raise ModelFileError(
            f"{where}: [elastic] type = {kind!r} is not known; use one of "
            + ", ".join(repr(t) for t in ELASTIC_TYPES)
        )
    need = ("k", "P", "R", "beta") if kind == "softhand_ligament" else ("k",)
    missing = [k for k in need if k not in tab]
    if missing:
        raise ModelFileError(
            f"{where}: [elastic] of type {kind!r} is missing {', '.join(missing)} (SI: k "
            "[N/m], P [-], R [m], beta [rad])"
        )
    out: dict[str, Any] = {"type": kind}
    for k, v in tab.items():
        if k == "type":
            continue
        allowed = ("k", "P", "R", "beta", "ks") if kind == "softhand_ligament" else ("k", "q0")
        if k not in allowed:
            raise ModelFileError(
                f"{where}: unknown key {k!r} in [elastic] of type {kind!r}; "
                f"keys: {', '.join(allowed)}"
            )
        out[k] = _floats(v, f"{where}: [elastic] {k}")
    if "ks" in out:
        out["ks"] = out["ks"][0]
    return out


def elastic_field(params: Mapping[str, Any]):
    """The elastic field described by an ``[elastic]`` table (validated)."""
    from ..terms.elastic import LinearSpring, SoftHandLigament

    try:
        if params["type"] == "softhand_ligament":
            return SoftHandLigament(
                params["k"], params["P"], params["R"], params["beta"], params.get("ks", 80.0)
            )
        return LinearSpring(params["k"], params.get("q0", 0.0))
    except HandModelError as e:
        raise ModelFileError(f"[elastic]: {e}") from e


def elastic_table(elastic) -> dict[str, Any]:
    """The ``[elastic]`` table of a :class:`SoftHandLigament` or :class:`LinearSpring`."""
    from ..terms.elastic import LinearSpring, SoftHandLigament

    if isinstance(elastic, SoftHandLigament):
        return {
            "type": "softhand_ligament",
            "k": [float(x) for x in elastic.k],
            "P": [float(x) for x in elastic.P],
            "R": [float(x) for x in elastic.R],
            "beta": [float(x) for x in elastic.beta],
            "ks": float(elastic.ks),
        }
    if isinstance(elastic, LinearSpring):
        return {
            "type": "linear_spring",
            "k": [float(x) for x in elastic.k],
            "q0": [float(x) for x in elastic.q0],
        }
    raise ModelFileError(
        f"only SoftHandLigament and LinearSpring can be written to a model file, got "
        f"{type(elastic).__name__}"
    )


# ---------------------------------------------------------------------- whole hands
@dataclass(frozen=True)
class HandTable:
    """The ``[hand]`` table: what :meth:`Hand.from_urdf` needs beyond the URDF.

    Attributes:
        palm: Keep only the fingers leaving this link (a file with two hands), or ``None``.
        inputs: ``{joint: angle}`` [rad] of the joints driven per posture.
        tips: One tip for every finger (a link name or (3,) point [m] in the distal link
            frame), ``{finger: tip}``, or ``None``.
        phalanges: ``{finger: (links, ...)}`` to choose a finger's phalanges.
        where: The model file, for messages.
    """

    palm: str | None = None
    inputs: Mapping[str, float] = field(default_factory=dict)
    tips: str | tuple[float, ...] | Mapping[str, str | tuple[float, ...]] | None = None
    phalanges: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    where: str = "model"

    def __post_init__(self) -> None:
        w = self.where
        if self.palm is not None and not isinstance(self.palm, str):
            raise ModelFileError(
                f'{w}: [hand] palm must be a link name (palm = "link"), got {self.palm!r}'
            )
        inputs = self.inputs
        if isinstance(inputs, (list, tuple)):
            bad = [j for j in inputs if not isinstance(j, str)]
            if bad:
                raise ModelFileError(
                    f"{w}: [hand] inputs must be joint names, got {bad[0]!r}; or give a "
                    "[hand.inputs] table joint = angle [rad]"
                )
            inputs = {j: 0.0 for j in inputs}
        if not isinstance(inputs, Mapping):
            raise ModelFileError(
                f"{w}: [hand] inputs must be a list of joints or a table joint = angle "
                f"[rad], got {self.inputs!r}"
            )
        inputs = {str(j): _floats(v, f"{w}: [hand.inputs] {j}", 1)[0] for j, v in inputs.items()}
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "tips", _tips(self.tips, w))
        phal = self.phalanges
        if not isinstance(phal, Mapping):
            raise ModelFileError(
                f"{w}: [hand.phalanges] must be a table finger = [links], got {phal!r}"
            )
        out = {}
        for k, links in phal.items():
            ok = isinstance(links, (list, tuple)) and all(isinstance(x, str) for x in links)
            if not ok or not links:
                raise ModelFileError(
                    f"{w}: [hand.phalanges] {k} must be a list of link names, base to tip, "
                    f"got {links!r}"
                )
            out[str(k)] = tuple(links)
        object.__setattr__(self, "phalanges", out)

    def to_dict(self) -> dict[str, Any]:
        """The ``[hand]`` table (sub-tables as nested mappings)."""
        out: dict[str, Any] = {}
        if self.palm is not None:
            out["palm"] = self.palm
        if isinstance(self.tips, tuple):
            out["tips"] = list(self.tips)
        elif self.tips is not None and not isinstance(self.tips, Mapping):
            out["tips"] = self.tips
        if self.inputs:
            out["inputs"] = dict(self.inputs)
        if isinstance(self.tips, Mapping):
            out["tips"] = {k: v if isinstance(v, str) else list(v) for k, v in self.tips.items()}
        if self.phalanges:
            out["phalanges"] = {k: list(v) for k, v in self.phalanges.items()}
        return out


def _tip(value, where: str):
    if isinstance(value, str):
        return value
    t = _floats(value, where, 3)
    if len(t) != 3:
        raise ModelFileError(f"{where} must be a link name or [x, y, z] [m], got {value!r}")
    return t


def _tips(tips, where: str):
    if tips is None:
        return None
    if isinstance(tips, Mapping):
        return {str(k): _tip(v, f"{where}: [hand.tips] {k}") for k, v in tips.items()}
    return _tip(tips, f"{where}: [hand] tips")


def _link_values(table: Mapping, name: str, size: int | None, where: str) -> dict:
    if not isinstance(table, Mapping):
        raise ModelFileError(f"{where}: [{name}] must be a table link = ..., got {table!r}")
    out = {}
    for link, v in table.items():
        if size is None:
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            x = float(v) if ok else math.nan
            if not (math.isfinite(x) and x > 0):
                raise ModelFileError(
                    f"{where}: [masses] {link} must be a mass > 0 [kg], got {v!r}"
                )
            out[str(link)] = x
            continue
        vals = _floats(v, f"{where}: [{name}] {link}")
        if len(vals) != size:
            what = "[x, y, z] [m]" if size == 3 else "[ixx, iyy, izz, ixy, ixz, iyz] [kg m^2]"
            raise ModelFileError(f"{where}: [{name}] {link} must be {what}, got {v!r}")
        out[str(link)] = vals
    return out


# ---------------------------------------------------------------------- the model file
@dataclass(frozen=True)
class ModelFile:
    """A parsed model file.

    Attributes:
        path: The model file (``None`` if built in memory).
        urdf: The URDF file, absolute.
        name: A label for the finger.
        gravity: (3,) gravity in the base frame [m/s^2] for logs without a base IMU.
        r: Tendon moment arms per coordinate [m].
        alpha: Motor constant [N/A]; ``None`` if the file gives no ``[motor]``.
        current_offset: Motor current at zero force [A].
        elastic_params: The ``[elastic]`` table, or ``None``.
        contacts: ``{link: {"point": [...], "direction": [...]}}`` [m].
        coupling: ``{joint: [master, multiplier, offset]}``.
        locked: ``{joint: angle}`` [rad].
        phalanges, tip, package_dirs, ignore_mimic: Passed to :meth:`Finger.from_urdf`.
        hand_table: The ``[hand]`` table (:class:`HandTable`), ``None`` for a single
            finger.
        roles: The ``[roles]`` table as :class:`~handmodel.model.roles.CouplingRoles`
            (``None``: the library's defaults for a hand, the file's ``<mimic>`` tags
            as constraints for a finger).
        masses: ``{link: mass}`` [kg] replacing the URDF's (hands only).
        com: ``{link: (x, y, z)}`` centres of mass in the link frame [m].
        inertia: ``{link: (ixx, iyy, izz, ixy, ixz, iyz)}`` about the centre of mass
            [kg m^2].
    """

    path: Path | None
    urdf: Path
    name: str = "finger"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    r: tuple[float, ...] | None = None
    alpha: float | None = None
    current_offset: float = 0.0
    elastic_params: Mapping[str, Any] | None = None
    contacts: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    coupling: Mapping[str, Any] = field(default_factory=dict)
    locked: Mapping[str, float] = field(default_factory=dict)
    phalanges: tuple[str, ...] | None = None
    tip: str | tuple[float, ...] | None = None
    package_dirs: tuple[str, ...] = ()
    ignore_mimic: tuple[str, ...] = ()
    hand_table: HandTable | None = None
    roles: Any = None
    masses: Mapping[str, float] = field(default_factory=dict)
    com: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    inertia: Mapping[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from ..model.roles import CouplingRoles

        where = str(self.path or "model")
        if self.roles is not None and not isinstance(self.roles, CouplingRoles):
            if not isinstance(self.roles, Mapping):
                raise ModelFileError(
                    f"{where}: [roles] must be a table (keys rigid, synergy, rigid_rules, "
                    f"synergy_patterns, synergy_joints, use_mimic), got {self.roles!r}"
                )
            try:
                roles = CouplingRoles.from_mapping(self.roles)
            except HandModelError as e:
                raise ModelFileError(f"{where}: [roles]: {e}") from e
            object.__setattr__(self, "roles", roles)
        if self.hand_table is not None and not isinstance(self.hand_table, HandTable):
            if not isinstance(self.hand_table, Mapping):
                raise ModelFileError(f"{where}: [hand] must be a table, got {self.hand_table!r}")
            bad = sorted(set(self.hand_table) - set(_HAND_KEYS))
            if bad:
                raise ModelFileError(
                    f"{where}: unknown key(s) {', '.join(bad)} in [hand]; keys: "
                    + ", ".join(_HAND_KEYS)
                    + " (package_dirs belongs in [model], locked joints in [locked])"
                )
            table = HandTable(**dict(self.hand_table), where=where)
            object.__setattr__(self, "hand_table", table)
        masses = _link_values(self.masses, "masses", None, where)
        com = _link_values(self.com, "com", 3, where)
        inertia = _link_values(self.inertia, "inertia", 6, where)
        for name, tab in (("com", com), ("inertia", inertia)):
            missing = sorted(set(tab) - set(masses))
            if missing:
                raise ModelFileError(
                    f"{where}: [{name}] {missing[0]} has no mass; add it to [masses] "
                    f"({missing[0]} = kg)"
                )
        if masses and self.hand_table is None:
            raise ModelFileError(
                f"{where}: [masses] needs a [hand] table: masses are replaced on whole "
                "hands (Hand.with_masses); add an empty [hand] table to read a single "
                "finger as a one-finger hand and use ModelFile.hand()"
            )
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)
        if self.hand_table is not None:
            for key in ("phalanges", "tip"):
                if getattr(self, key) is not None:
                    alt = "[hand.phalanges] finger = [links]" if key == "phalanges" else "tips"
                    raise ModelFileError(
                        f"{where}: [model] {key} is for a single finger; with a [hand] "
                        f"table use [hand] {alt}"
                    )
            if self.ignore_mimic:
                raise ModelFileError(
                    f"{where}: [model] ignore_mimic is for a single finger; with a [hand] "
                    "table say which couplings are synergies in [roles] (synergy = {...} "
                    "or synergy_patterns = [...])"
                )
        if self.roles is not None and self.ignore_mimic:
            raise ModelFileError(
                f"{where}: [model] ignore_mimic and [roles] both say which <mimic> tags "
                "are not constraints; keep one (in [roles]: synergy = {joint = ratio})"
            )
        g = _floats(self.gravity, f"{where}: [model] gravity", 3)
        if len(g) != 3:
            raise ModelFileError(f"{where}: [model] gravity must be 3 numbers [m/s^2]")
        object.__setattr__(self, "gravity", g)
        if self.alpha is not None and not (np.isfinite(self.alpha) and self.alpha > 0):
            raise ModelFileError(f"{where}: [motor] alpha must be > 0 [N/A], got {self.alpha}")
        if self.r is not None:
            object.__setattr__(self, "r", _floats(self.r, f"{where}: [transmission] r"))

    # -------------------------------------------------------------- building objects
    def _check_urdf(self) -> None:
        if not self.urdf.is_file():
            raise ModelFileError(
                f"{self.path}: [model] urdf = {self.urdf} does not exist (paths are relative "
                "to the model file)"
            )

    def _merged_roles(self):
        """``[roles]`` with the ``[coupling]`` entries added as rigid couplings."""
        roles = self.roles
        spec = {k: tuple(v) for k, v in self.coupling.items()}
        if roles is None or not spec:
            return roles
        both = sorted(set(spec) & (set(roles.rigid) | set(roles.synergy)))
        if both:
            raise ModelFileError(
                f"{self.path}: joint {both[0]!r} is in [coupling] and in [roles]; give it in "
                "one of the two"
            )
        return dataclasses.replace(roles, rigid={**roles.rigid, **spec})

    def finger(self):
        """The :class:`~handmodel.model.finger.Finger` this file describes.

        With a ``[roles]`` table the couplings are sorted by it (rigid constraints
        projected out, synergy couplings left free, synergy joints held by ``[locked]``
        or at 0); without one, every ``<mimic>`` tag is a constraint unless named in
        ``ignore_mimic``.

        Raises:
            ModelFileError: The URDF is missing, the file describes a whole hand, or the
                finger cannot be built (the message names the model file and the
                underlying cause).
        """
        from ..description import urdf as _urdf
        from ..model.finger import Finger

        if self.hand_table is not None:
            raise ModelFileError(
                f"{self.path}: the file describes a whole hand ([hand] table); use "
                "ModelFile.hand() and hand.finger(name), or remove [hand] for one finger"
            )
        self._check_urdf()
        contacts = {k: (v["point"], v["direction"]) for k, v in self.contacts.items()}
        try:
            if self.roles is None:
                finger = Finger.from_urdf(
                    self.urdf,
                    contacts or None,
                    coupling={k: tuple(v) for k, v in self.coupling.items()} or None,
                    ignore_mimic=self.ignore_mimic,
                    locked=dict(self.locked) or None,
                    phalanges=self.phalanges,
                    tip=self.tip,
                    package_dirs=self.package_dirs or None,
                )
            else:
                robot = _urdf.load(self.urdf, self.package_dirs or None)
                split = self._merged_roles().resolve(robot.movable_joints, robot.mimics)
                finger = Finger.from_description(
                    robot,
                    contacts or None,
                    coupling=split.coupling(self.locked),
                    locked=dict(self.locked) or None,
                    phalanges=self.phalanges,
                    tip=self.tip,
                    name=self.name,
                )
        except HandModelError as e:
            raise ModelFileError(f"{self.path}: {e}") from e
        finger.name = self.name
        return finger

    def hand(self):
        """The :class:`~handmodel.model.hand.Hand` this file describes (a ``[hand]`` table).

        The couplings are sorted by ``[roles]`` (default :class:`CouplingRoles()`,
        SoftHand-style names) with the ``[coupling]`` entries added as rigid couplings;
        ``[locked]`` holds joints; ``[contacts.<link>]`` goes to the finger that has the
        link as a phalanx; ``[masses]``, ``[com]`` and ``[inertia]`` replace the URDF's
        inertias (:meth:`Hand.with_masses`).

        Raises:
            ModelFileError: The file has no ``[hand]`` table, the URDF is missing, a
                contact's link is no finger's phalanx, or the hand cannot be built (the
                message names the model file, the table and the underlying cause).
        """
        from ..description import urdf as _urdf
        from ..model.hand import Hand

        ht = self.hand_table
        if ht is None:
            raise ModelFileError(
                f"{self.path}: no [hand] table; add one (it may be empty) to read the URDF "
                "as a whole hand, or use ModelFile.finger() for one finger"
            )
        self._check_urdf()
        roles = self._merged_roles()
        if roles is None:
            spec = {k: tuple(v) for k, v in self.coupling.items()}
            couplings = spec or None
        else:
            couplings = roles
        kwargs = {
            "locked": dict(self.locked) or None,
            "inputs": dict(ht.inputs),
            "palm": ht.palm,
            "tips": ht.tips,
            "phalanges": dict(ht.phalanges) or None,
        }
        try:
            robot = _urdf.load(self.urdf, self.package_dirs or None)
            hand = Hand.from_description(robot, couplings, **kwargs)
        except HandModelError as e:
            raise ModelFileError(
                f"{self.path}: cannot build the hand ([hand], [locked], [roles], [coupling]): {e}"
            ) from e
        if self.contacts:
            owner = {p: k for k, f in hand.fingers.items() for p in f.phalanges}
            per_finger: dict[str, dict[str, Any]] = {}
            for link, c in self.contacts.items():
                if link not in owner:
                    raise ModelFileError(
                        f"{self.path}: [contacts.{link}]: {link!r} is no finger's phalanx; "
                        f"phalanges: {', '.join(owner)}"
                    )
                per_finger.setdefault(owner[link], {})[link] = (c["point"], c["direction"])
            try:
                hand = Hand.from_description(robot, couplings, contacts=per_finger, **kwargs)
            except HandModelError as e:
                raise ModelFileError(f"{self.path}: [contacts]: {e}") from e
        if self.masses:
            try:
                hand = hand.with_masses(
                    self.masses, com=dict(self.com) or None, inertia=dict(self.inertia) or None
                )
            except HandModelError as e:
                raise ModelFileError(f"{self.path}: [masses]: {e}") from e
        return hand

    def elastic(self):
        """The elastic field, or ``None`` if the file has no ``[elastic]`` table."""
        return None if self.elastic_params is None else elastic_field(self.elastic_params)

    def transmission(self):
        """The :class:`~handmodel.terms.transmission.Transmission`.

        Raises:
            ModelFileError: The file has no ``[transmission] r``.
        """
        from ..terms.transmission import Transmission

        if self.r is None:
            raise ModelFileError(
                f"{self.path}: no [transmission] table; add r = [...] (the tendon moment "
                "arm on each coordinate [m])"
            )
        return Transmission(self.r)

    def motor(self):
        """The :class:`~handmodel.terms.transmission.Motor`.

        Raises:
            ModelFileError: The file has no ``[motor] alpha``.
        """
        from ..terms.transmission import Motor

        if self.alpha is None:
            raise ModelFileError(
                f"{self.path}: no [motor] alpha; add it (tendon force per ampere [N/A]) or "
                "log the tendon force directly"
            )
        return Motor(self.alpha, self.current_offset)

    def estimator(self, method: str = "paper", finger=None, **kwargs):
        """A :class:`~handmodel.estimation.estimator.ContactEstimator` for this model.

        Args:
            method: A registered method (:mod:`handmodel.estimation.methods`).
            finger: A finger already built from this file (saves a reload).
            **kwargs: Passed to the estimator (``max_condition``, the method's
                options, ...).

        Raises:
            ModelFileError: No ``[elastic]`` or ``[transmission]`` table.
        """
        from ..estimation.estimator import ContactEstimator

        if self.elastic_params is None:
            raise ModelFileError(
                f"{self.path}: no [elastic] table; calibrate one (handmodel calibrate) and "
                "pass it with --params, or add it to the model file"
            )
        fg = finger if finger is not None else self.finger()
        try:
            return ContactEstimator(
                fg, self.elastic(), self.transmission(), method=method, **kwargs
            )
        except HandModelError as e:
            raise ModelFileError(f"{self.path}: {e}") from e

    def with_elastic(self, elastic) -> ModelFile:
        """A copy with another ``[elastic]`` table: a field, a table, or a parameters
        file's contents (see :func:`load_params`)."""
        if isinstance(elastic, Mapping):
            params = _elastic_from_table(elastic, str(self.path))
        else:
            params = elastic_table(elastic)
        values = {f: getattr(self, f) for f in self.__dataclass_fields__}
        values["elastic_params"] = params
        return ModelFile(**values)

    # -------------------------------------------------------------- writing
    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The TOML document, with the URDF path relative to the file's folder."""
        base = self.path.parent if self.path is not None else Path.cwd()
        try:
            urdf = os.path.relpath(self.urdf, base)
        except ValueError:  # another drive (Windows)
            urdf = str(self.urdf)
        model: dict[str, Any] = {"urdf": Path(urdf).as_posix(), "name": self.name}
        model["gravity"] = list(self.gravity)
        if self.phalanges is not None:
            model["phalanges"] = list(self.phalanges)
        if self.tip is not None:
            model["tip"] = self.tip if isinstance(self.tip, str) else list(self.tip)
        if self.package_dirs:
            model["package_dirs"] = list(self.package_dirs)
        if self.ignore_mimic:
            model["ignore_mimic"] = list(self.ignore_mimic)
        doc: dict[str, dict[str, Any]] = {"model": model}
        if self.r is not None:
            doc["transmission"] = {"r": list(self.r)}
        if self.alpha is not None:
            doc["motor"] = {"alpha": self.alpha, "offset": self.current_offset}
        if self.elastic_params is not None:
            doc["elastic"] = dict(self.elastic_params)
        if self.contacts:
            doc["contacts"] = {k: dict(v) for k, v in self.contacts.items()}
        if self.coupling:
            doc["coupling"] = {k: list(v) for k, v in self.coupling.items()}
        if self.locked:
            doc["locked"] = dict(self.locked)
        if self.hand_table is not None:
            doc["hand"] = self.hand_table.to_dict()
        if self.roles is not None:
            roles = self.roles.to_mapping()
            doc["roles"] = {k: v for k, v in roles.items() if v != {}}
        if self.masses:
            doc["masses"] = dict(self.masses)
        if self.com:
            doc["com"] = {k: list(v) for k, v in self.com.items()}
        if self.inertia:
            doc["inertia"] = {k: list(v) for k, v in self.inertia.items()}
        return doc

    def save(self, path: str | os.PathLike, header: str = "handmodel model file (SI)") -> Path:
        """Write the model file atomically; the URDF path is stored relative to ``path``."""
        path = Path(path).resolve()
        values = {f: getattr(self, f) for f in self.__dataclass_fields__}
        values["path"] = path
        return write_text_atomic(path, toml_dumps(ModelFile(**values).to_dict(), header))


def loads(text: str, path: str | os.PathLike | None = None) -> ModelFile:
    """Parse model-file text; relative paths are taken from ``path``'s folder (default:
    the current directory).

    Raises:
        ModelFileError: Invalid TOML, a missing key, or an invalid value; the message
            names the file, the table and the key.
    """
    p = Path(path).resolve() if path is not None else None
    where = str(p) if p is not None else "<string>"
    doc = _toml_loads(text, where)
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise ModelFileError(
            f"{where}: unknown table(s) {', '.join(sorted(unknown))}; tables: "
            + ", ".join(sorted(_TOP_KEYS))
        )
    model = _table(doc, "model", where)
    if "urdf" not in model:
        raise ModelFileError(f'{where}: [model] needs urdf = "path/to/finger.urdf"')
    bad = set(model) - _MODEL_KEYS
    if bad:
        raise ModelFileError(
            f"{where}: unknown key(s) {', '.join(sorted(bad))} in [model]; keys: "
            + ", ".join(sorted(_MODEL_KEYS))
        )
    base = p.parent if p is not None else Path.cwd()
    urdf = Path(model["urdf"])
    urdf = (urdf if urdf.is_absolute() else base / urdf).resolve()
    dirs = tuple(
        str((Path(d) if Path(d).is_absolute() else base / d).resolve())
        for d in model.get("package_dirs", ())
    )
    tr = _table(doc, "transmission", where)
    motor = _table(doc, "motor", where)
    el = doc.get("elastic")
    contacts = _table(doc, "contacts", where)
    for link, c in contacts.items():
        if not isinstance(c, Mapping) or set(c) != {"point", "direction"}:
            raise ModelFileError(
                f"{where}: [contacts.{link}] needs exactly point = [x, y, z] [m] and "
                "direction = [x, y, z] (link frame)"
            )
        contacts[link] = {
            "point": _floats(c["point"], f"{where}: [contacts.{link}] point"),
            "direction": _floats(c["direction"], f"{where}: [contacts.{link}] direction"),
        }
    coupling = _table(doc, "coupling", where)
    for j, spec in coupling.items():
        ok = isinstance(spec, list) and 1 <= len(spec) <= 3 and isinstance(spec[0], str)
        if not ok:
            raise ModelFileError(
                f"{where}: [coupling] {j} must be [master, multiplier, offset], got {spec!r}"
            )
    locked = {
        j: _floats(v, f"{where}: [locked] {j}")[0] for j, v in _table(doc, "locked", where).items()
    }
    tip = model.get("tip")
    if tip is not None and not isinstance(tip, str):
        tip = _floats(tip, f"{where}: [model] tip")
    try:
        return ModelFile(
            path=p,
            urdf=urdf,
            name=str(model.get("name", urdf.stem)),
            gravity=model.get("gravity", (0.0, 0.0, -9.81)),
            r=tr["r"] if "r" in tr else None,
            alpha=float(motor["alpha"]) if "alpha" in motor else None,
            current_offset=float(motor.get("offset", 0.0)),
            elastic_params=None if el is None else _elastic_from_table(el, where),
            contacts=contacts,
            coupling=coupling,
            locked=locked,
            phalanges=tuple(model["phalanges"]) if "phalanges" in model else None,
            tip=tip,
            package_dirs=dirs,
            ignore_mimic=tuple(model.get("ignore_mimic", ())),
            hand_table=doc.get("hand"),
            roles=doc.get("roles"),
            masses=doc.get("masses", {}),
            com=doc.get("com", {}),
            inertia=doc.get("inertia", {}),
        )
    except (TypeError, ValueError) as e:
        raise ModelFileError(f"{where}: invalid value: {e}") from e


def load(path: str | os.PathLike) -> ModelFile:
    """Read a model file (see the module docstring for the format).

    Raises:
        ModelFileError: The file is missing or invalid.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ModelFileError(f"cannot read model file {p}: {e.strerror or e}") from e
    return loads(text, p)


def load_params(path: str | os.PathLike) -> dict[str, Any]:
    """Read a parameters file: ``{"elastic": {...}, "calibration": {...}}``.

    Raises:
        ModelFileError: Missing file or no valid ``[elastic]`` table.
    """
    p = Path(path)
    try:
        doc = _toml_loads(p.read_text(encoding="utf-8"), str(p))
    except OSError as e:
        raise ModelFileError(f"cannot read parameters file {p}: {e.strerror or e}") from e
    if "elastic" not in doc:
        raise ModelFileError(f"{p}: a parameters file needs an [elastic] table")
    return {
        "elastic": _elastic_from_table(doc["elastic"], str(p)),
        "calibration": dict(doc.get("calibration", {})),
    }


def save_params(
    path: str | os.PathLike, elastic, calibration: Mapping[str, Any] | None = None
) -> Path:
    """Write a parameters file (``[elastic]`` and ``[calibration]``) atomically."""
    doc: dict[str, dict[str, Any]] = {"elastic": elastic_table(elastic)}
    if calibration:
        doc["calibration"] = dict(calibration)
    return write_text_atomic(
        path, toml_dumps(doc, "handmodel elastic parameters (SI: k [N/m], R [m], beta [rad])")
    )
