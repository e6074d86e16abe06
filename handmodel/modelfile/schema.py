"""Model-file types and their validation: :class:`ModelFile`, :class:`HandTable`.

The format is described in :mod:`handmodel.modelfile`. :func:`loads` / :func:`load` parse
and validate a file into a :class:`ModelFile`; :meth:`ModelFile.save` writes it back
(:mod:`handmodel.modelfile.toml`); :meth:`ModelFile.finger`, :meth:`ModelFile.hand` and
:meth:`ModelFile.estimator` delegate to the composition root
(:mod:`handmodel.modelfile.build`). The ``[hand]`` table is a :class:`HandTable`
(:mod:`handmodel.modelfile.hand_table`); parameters files (``handmodel calibrate``) are
read and written by :func:`load_params` / :func:`save_params`
(:mod:`handmodel.modelfile.params`); all three stay importable from here.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ModelFileError
from . import build as _build
from ._checks import (
    as_roles,
    contacts_table,
    coupling_table,
    floats,
    known_keys,
    link_values,
    model_table,
    number,
    table,
)
from .elastic import ELASTIC_TYPES, elastic_field, elastic_params, elastic_table
from .hand_table import HandTable, as_hand_table
from .params import load_params, save_params
from .toml import read_toml, toml_loads, write_toml

__all__ = [
    "ELASTIC_TYPES",
    "HandTable",
    "ModelFile",
    "elastic_field",
    "elastic_table",
    "from_document",
    "load",
    "load_params",
    "loads",
    "save_params",
]

_MODEL_HEADER = "handmodel model file (SI)"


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
        closing: +1/-1 for a finger, ``{finger: +1 | -1}`` for a hand (the side it
            closes toward, :mod:`handmodel.model.closing`); ``None``: from the file.
        xacro_args: ``{name: value}`` for a ``.xacro`` URDF's ``<xacro:arg>``s.
        hand_table: The ``[hand]`` table (:class:`HandTable`), ``None`` for a single
            finger.
        roles: The ``[roles]`` table as :class:`~handmodel.model.roles.CouplingRoles`
            (``None``: the library's defaults for a hand, the file's ``<mimic>`` tags
            as constraints for a finger).
        masses: ``{link: mass}`` [kg] replacing the URDF's (hands only).
        com: ``{link: (x, y, z)}`` centres of mass in the link frame [m].
        inertia: ``{link: (ixx, iyy, izz, ixy, ixz, iyz)}`` about the centre of mass
            [kg m^2].

    Raises:
        ModelFileError: A table of the wrong form, or tables that contradict each other
            (the message names the file, the table and the key).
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
    closing: Any = None
    xacro_args: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        where = str(self.path or "model")
        object.__setattr__(self, "roles", as_roles(self.roles, where))
        object.__setattr__(self, "hand_table", as_hand_table(self.hand_table, where))
        self._set_inertials(where)
        if self.hand_table is not None:
            self._check_hand_keys(where)
        if self.roles is not None and self.ignore_mimic:
            raise ModelFileError(
                f"{where}: [model] ignore_mimic and [roles] both say which <mimic> tags "
                "are not constraints; keep one (in [roles]: synergy = {joint = ratio})"
            )
        g = floats(self.gravity, f"{where}: [model] gravity", 3)
        if len(g) != 3:
            raise ModelFileError(f"{where}: [model] gravity must be 3 numbers [m/s^2]")
        object.__setattr__(self, "gravity", g)
        if self.alpha is not None and not (np.isfinite(self.alpha) and self.alpha > 0):
            raise ModelFileError(f"{where}: [motor] alpha must be > 0 [N/A], got {self.alpha}")
        if self.r is not None:
            object.__setattr__(self, "r", floats(self.r, f"{where}: [transmission] r"))

    def _set_inertials(self, where: str) -> None:
        masses = link_values(self.masses, "masses", None, where)
        com = link_values(self.com, "com", 3, where)
        inertia = link_values(self.inertia, "inertia", 6, where)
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

    def _check_hand_keys(self, where: str) -> None:
        """Single-finger ``[model]`` keys are refused beside a ``[hand]`` table."""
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

    # -------------------------------------------------------------- building objects
    def finger(self):
        """The :class:`~handmodel.model.finger.Finger` this file describes (see
        :func:`handmodel.modelfile.build.finger`).

        Raises:
            ModelFileError: The URDF is missing, the file describes a whole hand, or the
                finger cannot be built.
        """
        return _build.finger(self)

    def hand(self):
        """The :class:`~handmodel.model.hand.Hand` this file describes (a ``[hand]`` table;
        see :func:`handmodel.modelfile.build.hand`), built once.

        Raises:
            ModelFileError: No ``[hand]`` table, the URDF is missing, a contact's link is
                no finger's phalanx, or the hand cannot be built.
        """
        return _build.hand(self)

    def elastic(self):
        """The elastic field, or ``None`` if the file has no ``[elastic]`` table."""
        return None if self.elastic_params is None else elastic_field(self.elastic_params)

    def transmission(self):
        """The :class:`~handmodel.terms.transmission.Transmission`.

        Raises:
            ModelFileError: The file has no ``[transmission] r``.
        """
        return _build.transmission(self)

    def motor(self):
        """The :class:`~handmodel.terms.transmission.Motor`.

        Raises:
            ModelFileError: The file has no ``[motor] alpha``.
        """
        return _build.motor(self)

    def estimator(self, method: str = "paper", finger=None, **kwargs):
        """A :class:`~handmodel.estimation.estimator.ContactEstimator` for this model.

        Args:
            method: A registered method (:mod:`handmodel.estimation.methods`).
            finger: A finger already built from this file (saves a reload).
            **kwargs: Passed to the estimator (``max_condition``, the method's
                options, ...).

        Raises:
            ParameterError: An unknown method (the message lists the registered ones).
            ModelFileError: No ``[elastic]`` or ``[transmission]`` table.
        """
        return _build.estimator(self, method, finger, **kwargs)

    def hand_estimator(self, method: str = "paper", hand=None, **kwargs):
        """A :class:`~handmodel.estimation.hand.HandEstimator` for a ``[hand]`` file: its
        ``[transmission]`` and ``[elastic]`` vectors run over the hand's coordinates,
        fingers in order (:mod:`handmodel.modelfile.hand_terms`).

        Args:
            method: A registered method.
            hand: A hand already built from this file (saves a reload).
            **kwargs: Passed to every finger's estimator.

        Raises:
            ParameterError: An unknown method (the message lists the registered ones).
            ModelFileError: No ``[hand]``, ``[elastic]`` or ``[transmission]`` table, or
                vectors not of one value per coordinate.
        """
        from .hand_terms import hand_estimator

        return hand_estimator(self, method, hand, **kwargs)

    def with_elastic(self, elastic) -> ModelFile:
        """A copy with another ``[elastic]`` table: a field, a table, or a parameters
        file's contents (see :func:`load_params`)."""
        if isinstance(elastic, Mapping):
            params = elastic_params(elastic, str(self.path))
        else:
            params = elastic_table(elastic)
        return dataclasses.replace(self, elastic_params=params)

    # -------------------------------------------------------------- writing
    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The TOML document, with the URDF path relative to the file's folder."""
        doc: dict[str, dict[str, Any]] = {"model": self._model_table(), **self._terms()}
        if self.hand_table is not None:
            doc["hand"] = self.hand_table.to_dict()
        if self.roles is not None:
            doc["roles"] = {k: v for k, v in self.roles.to_mapping().items() if v != {}}
        doc.update(self._keyed_tables())
        return {k: doc[k] for k in _DOC_ORDER if k in doc}

    def _keyed_tables(self) -> dict[str, dict[str, Any]]:
        """The per-link and per-joint tables, those that are not empty."""
        tables: dict[str, dict[str, Any]] = {
            "contacts": {k: dict(v) for k, v in self.contacts.items()},
            "coupling": {k: list(v) for k, v in self.coupling.items()},
            "locked": dict(self.locked),
            "masses": dict(self.masses),
            "com": {k: list(v) for k, v in self.com.items()},
            "inertia": {k: list(v) for k, v in self.inertia.items()},
        }
        return {k: v for k, v in tables.items() if v}

    def _terms(self) -> dict[str, dict[str, Any]]:
        """``[transmission]``, ``[motor]`` and ``[elastic]``, those the file has."""
        doc: dict[str, dict[str, Any]] = {}
        if self.r is not None:
            doc["transmission"] = {"r": list(self.r)}
        if self.alpha is not None:
            doc["motor"] = {"alpha": self.alpha, "offset": self.current_offset}
        if self.elastic_params is not None:
            doc["elastic"] = dict(self.elastic_params)
        return doc

    def _model_table(self) -> dict[str, Any]:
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
        for key in ("closing", "xacro_args"):
            if getattr(self, key) is not None:
                model[key] = getattr(self, key)
        return model

    def save(self, path: str | os.PathLike, header: str = _MODEL_HEADER) -> Path:
        """Write the model file atomically; the URDF path is stored relative to ``path``.

        Raises:
            OutputError: The file cannot be written.
        """
        path = Path(path).resolve()
        doc = dataclasses.replace(self, path=path).to_dict()
        return write_toml(path, doc, header, what="model file")


#: The tables of a model file, in the order a written file lists them.
_DOC_ORDER = (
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
)


# ---------------------------------------------------------------------- reading
def loads(text: str, path: str | os.PathLike | None = None) -> ModelFile:
    """Parse model-file text; relative paths are taken from ``path``'s folder (default:
    the current directory).

    Raises:
        ModelFileError: Invalid TOML, a missing key, or an invalid value; the message
            names the file, the table and the key.
    """
    p = Path(path).resolve() if path is not None else None
    where = str(p) if p is not None else "<string>"
    return from_document(toml_loads(text, where), p)


def from_document(doc: Mapping[str, Any], path: Path | None = None) -> ModelFile:
    """A :class:`ModelFile` from a parsed TOML document (see :func:`loads`).

    Raises:
        ModelFileError: An unknown table or key, a missing key, or an invalid value.
    """
    where = str(path) if path is not None else "<string>"
    unknown = set(doc) - set(_DOC_ORDER)
    if unknown:
        raise ModelFileError(
            f"{where}: unknown table(s) {', '.join(sorted(unknown))}; tables: "
            + ", ".join(sorted(_DOC_ORDER))
        )
    base = path.parent if path is not None else Path.cwd()
    model = model_table(table(doc, "model", where), where)
    urdf = _resolve(model["urdf"], base)
    tip = model.get("tip")
    if tip is not None and not isinstance(tip, str):
        tip = floats(tip, f"{where}: [model] tip")
    try:
        return ModelFile(
            path=path,
            urdf=urdf,
            name=str(model.get("name", urdf.stem)),
            gravity=model.get("gravity", (0.0, 0.0, -9.81)),
            **_terms(doc, where),
            contacts=contacts_table(table(doc, "contacts", where), where),
            coupling=coupling_table(table(doc, "coupling", where), where),
            locked={
                j: number(v, f"{where}: [locked] {j}", "rad")
                for j, v in table(doc, "locked", where).items()
            },
            phalanges=tuple(model["phalanges"]) if "phalanges" in model else None,
            tip=tip,
            package_dirs=tuple(str(_resolve(d, base)) for d in model.get("package_dirs", ())),
            ignore_mimic=tuple(model.get("ignore_mimic", ())),
            hand_table=doc.get("hand"),
            roles=doc.get("roles"),
            masses=doc.get("masses", {}),
            com=doc.get("com", {}),
            inertia=doc.get("inertia", {}),
            closing=model.get("closing"),
            xacro_args=model.get("xacro_args"),
        )
    except (TypeError, ValueError) as e:
        raise ModelFileError(f"{where}: invalid value: {e}") from e


def _terms(doc: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The :class:`ModelFile` fields of ``[transmission]``, ``[motor]``, ``[elastic]``."""
    tr = table(doc, "transmission", where)
    motor = table(doc, "motor", where)
    known_keys(tr, ("r",), "transmission", where)
    known_keys(motor, ("alpha", "offset"), "motor", where)
    el = doc.get("elastic")
    alpha = motor.get("alpha")
    return {
        "r": tr["r"] if "r" in tr else None,
        "alpha": None if alpha is None else number(alpha, f"{where}: [motor] alpha", "N/A"),
        "current_offset": number(motor.get("offset", 0.0), f"{where}: [motor] offset", "A"),
        "elastic_params": None if el is None else elastic_params(el, where),
    }


def _resolve(path: str, base: Path) -> Path:
    p = Path(path)
    return (p if p.is_absolute() else base / p).resolve()


def load(path: str | os.PathLike) -> ModelFile:
    """Read a model file (see :mod:`handmodel.modelfile` for the format).

    Raises:
        ModelFileError: The file is missing or invalid.
    """
    p = Path(path)
    return from_document(read_toml(p, "model file", where=str(p.resolve())), p.resolve())
