"""The composition root of model files: a :class:`ModelFile` to library objects.

Each function takes a validated :class:`~handmodel.modelfile.schema.ModelFile` and builds
what it describes, loading the URDF once: :func:`finger`, :func:`hand` (the hand is built
once, with every ``[contacts.<link>]`` assigned beforehand to the finger whose chain moves
the link), :func:`estimator`, and the terms :func:`transmission` and :func:`motor` (the
elastic field: :func:`handmodel.modelfile.elastic.elastic_field`). Errors of the library
are re-raised as :class:`~handmodel.exceptions.ModelFileError` naming the model file and
the table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ..exceptions import ContactError, HandModelError, ModelFileError
from .elastic import elastic_field

if TYPE_CHECKING:  # pragma: no cover
    from ..description.urdf import RobotDescription
    from ..estimation.estimator import ContactEstimator
    from ..model.finger import Finger
    from ..model.hand import Hand, HandLayout, HandSpec
    from ..model.roles import CouplingRoles
    from ..terms.transmission import Motor, Transmission
    from .schema import HandTable, ModelFile

__all__ = ["estimator", "finger", "hand", "hand_spec", "merged_roles", "motor", "transmission"]


# ---------------------------------------------------------------------- shared steps
def _robot(mf: ModelFile) -> RobotDescription:
    """The URDF, loaded (its absence named as a model-file error)."""
    from ..description import urdf as _urdf

    if not mf.urdf.is_file():
        raise ModelFileError(
            f"{mf.path}: [model] urdf = {mf.urdf} does not exist (paths are relative "
            "to the model file)"
        )
    try:
        return _urdf.load(mf.urdf, mf.package_dirs or None, xacro_args=mf.xacro_args)
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: [model] urdf: {e}") from e


def merged_roles(mf: ModelFile) -> CouplingRoles | None:
    """``[roles]`` with the ``[coupling]`` entries added as rigid couplings.

    Raises:
        ModelFileError: A joint is in both tables.
    """
    roles = mf.roles
    spec = {k: tuple(v) for k, v in mf.coupling.items()}
    if roles is None or not spec:
        return roles
    both = sorted(set(spec) & (set(roles.rigid) | set(roles.synergy)))
    if both:
        raise ModelFileError(
            f"{mf.path}: joint {both[0]!r} is in [coupling] and in [roles]; give it in "
            "one of the two"
        )
    return dataclasses.replace(roles, rigid={**roles.rigid, **spec})


# ---------------------------------------------------------------------- fingers
def finger(mf: ModelFile) -> Finger:
    """The :class:`~handmodel.model.finger.Finger` a single-finger file describes.

    With a ``[roles]`` table the couplings are sorted by it (rigid constraints
    projected out, synergy couplings left free, synergy joints held by ``[locked]``
    or at 0); without one, every ``<mimic>`` tag is a constraint unless named in
    ``ignore_mimic``.

    Raises:
        ModelFileError: The URDF is missing, the file describes a whole hand, or the
            finger cannot be built.
    """
    from ..model.finger import Finger

    if mf.hand_table is not None:
        raise ModelFileError(
            f"{mf.path}: the file describes a whole hand ([hand] table); use "
            "ModelFile.hand() and hand.finger(name), or remove [hand] for one finger"
        )
    contacts = {k: (v["point"], v["direction"]) for k, v in mf.contacts.items()}
    robot = _robot(mf)
    common = {
        "locked": dict(mf.locked) or None,
        "phalanges": mf.phalanges,
        "tip": mf.tip,
        "name": mf.name,
        "closing": mf.closing,
    }
    try:
        roles = merged_roles(mf)  # None without [roles]
        if roles is None:
            coupling = {k: tuple(v) for k, v in mf.coupling.items()} or None
            return Finger.from_description(
                robot, contacts or None, coupling=coupling, ignore_mimic=mf.ignore_mimic, **common
            )
        split = roles.resolve(robot.movable_joints, robot.mimics)
        return Finger.from_description(
            robot, contacts or None, coupling=split.coupling(mf.locked), **common
        )
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: {e}") from e


# ---------------------------------------------------------------------- hands
def hand_spec(mf: ModelFile) -> HandSpec:
    """The :class:`~handmodel.model.hand.HandSpec` of a ``[hand]`` file, contacts aside
    (they are assigned to fingers by :func:`hand`)."""
    from ..model.hand import HandSpec

    ht = _hand_table(mf)
    roles: CouplingRoles | Mapping[str, object] | None = merged_roles(mf)
    if roles is None:
        roles = {k: tuple(v) for k, v in mf.coupling.items()} or None
    return HandSpec(
        roles=roles,
        locked=dict(mf.locked),
        inputs=dict(ht.inputs),
        palm=ht.palm,
        tips=ht.tips,
        phalanges=dict(ht.phalanges),
        closing=_hand_closing(mf),
    )


def _hand_table(mf: ModelFile) -> HandTable:
    """The file's ``[hand]`` table.

    Raises:
        ModelFileError: The file has none.
    """
    if mf.hand_table is None:
        raise ModelFileError(
            f"{mf.path}: no [hand] table; add one (it may be empty) to read the URDF "
            "as a whole hand, or use ModelFile.finger() for one finger"
        )
    return mf.hand_table


def _hand_closing(mf: ModelFile) -> dict[str, Any]:
    """``[model] closing`` of a hand file: a ``{finger: +1 | -1}`` table."""
    if mf.closing is None:
        return {}
    if not isinstance(mf.closing, Mapping):
        raise ModelFileError(
            f"{mf.path}: [model] closing of a hand must be a table {{finger = 1 or -1}}, "
            f"got {mf.closing!r}"
        )
    return dict(mf.closing)


def _contacts_by_finger(mf: ModelFile, robot, layout: HandLayout) -> dict[str, dict[str, Any]]:
    """``{finger: {link: (point, direction)}}`` from ``[contacts.<link>]``: each link goes
    to the finger whose chain moves it."""
    out: dict[str, dict[str, Any]] = {}
    for link, c in mf.contacts.items():
        owner = layout.owner(robot, link)
        if owner is None:
            raise ModelFileError(
                f"{mf.path}: [contacts.{link}]: {link!r} is no finger's phalanx (no finger "
                f"joint moves it); fingers: {', '.join(layout.chains)}"
            )
        out.setdefault(owner, {})[link] = (c["point"], c["direction"])
    return out


def hand(mf: ModelFile) -> Hand:
    """The :class:`~handmodel.model.hand.Hand` a file with a ``[hand]`` table describes.

    The couplings are sorted by ``[roles]`` (default :class:`CouplingRoles()`,
    SoftHand-style names) with the ``[coupling]`` entries added as rigid couplings;
    ``[locked]`` holds joints; ``[contacts.<link>]`` goes to the finger that has the
    link as a phalanx; ``[masses]``, ``[com]`` and ``[inertia]`` replace the URDF's
    inertias (:func:`~handmodel.model.inertia.with_inertias`). The hand is built once.

    Raises:
        ModelFileError: The file has no ``[hand]`` table, the URDF is missing, a
            contact's link is no finger's phalanx, or the hand cannot be built (the
            message names the model file, the table and the underlying cause).
    """
    from ..model.hand import Hand
    from ..model.inertia import with_inertias

    _hand_table(mf)
    robot = _robot(mf)
    spec = hand_spec(mf)
    try:
        layout = spec.resolve(robot)  # the fingers, before any is built
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: cannot build the hand ({_HAND_TABLES}): {e}") from e
    contacts = _contacts_by_finger(mf, robot, layout)
    if mf.masses:
        try:
            robot = with_inertias(
                robot, mf.masses, com=dict(mf.com) or None, inertia=dict(mf.inertia) or None
            )
        except HandModelError as e:
            raise ModelFileError(f"{mf.path}: [masses]: {e}") from e
    try:
        return Hand.build(robot, dataclasses.replace(spec, contacts=contacts))
    except ContactError as e:
        raise ModelFileError(f"{mf.path}: [contacts]: {e}") from e
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: cannot build the hand ({_HAND_TABLES}): {e}") from e


_HAND_TABLES = "[hand], [locked], [roles], [coupling]"


# ---------------------------------------------------------------------- terms
def transmission(mf: ModelFile) -> Transmission:
    """The :class:`~handmodel.terms.transmission.Transmission` of ``[transmission] r``.

    Raises:
        ModelFileError: The file has no ``[transmission] r``.
    """
    from ..terms.transmission import Transmission

    if mf.r is None:
        raise ModelFileError(
            f"{mf.path}: no [transmission] table; add r = [...] (the tendon moment "
            "arm on each coordinate [m])"
        )
    return Transmission(mf.r)


def motor(mf: ModelFile) -> Motor:
    """The :class:`~handmodel.terms.transmission.Motor` of ``[motor]``.

    Raises:
        ModelFileError: The file has no ``[motor] alpha``.
    """
    from ..terms.transmission import Motor

    if mf.alpha is None:
        raise ModelFileError(
            f"{mf.path}: no [motor] alpha; add it (tendon force per ampere [N/A]) or "
            "log the tendon force directly"
        )
    return Motor(mf.alpha, mf.current_offset)


def estimator(
    mf: ModelFile, method: str = "paper", prebuilt: Finger | None = None, **kwargs
) -> ContactEstimator:
    """A :class:`~handmodel.estimation.estimator.ContactEstimator` for a finger file.

    Args:
        mf: The model file.
        method: One of :data:`handmodel.estimation.estimator.METHODS`.
        prebuilt: A finger already built from this file (saves a reload).
        **kwargs: Passed to the estimator (``max_condition``, ...).

    Raises:
        ParameterError: An unknown method (the message lists the registered ones), as
            :class:`~handmodel.estimation.estimator.ContactEstimator` raises it.
        ModelFileError: No ``[elastic]`` or ``[transmission]`` table, or the estimator
            rejects the parameters.
    """
    from ..estimation.estimator import ContactEstimator

    if mf.elastic_params is None:
        raise ModelFileError(
            f"{mf.path}: no [elastic] table; calibrate one (handmodel calibrate) and "
            "pass it with --params, or add it to the model file"
        )
    from ..estimation.methods import get_method

    get_method(method)  # an unknown method is the caller's error, not the file's
    fg = prebuilt if prebuilt is not None else finger(mf)
    try:
        return ContactEstimator(
            fg, elastic_field(mf.elastic_params), transmission(mf), method=method, **kwargs
        )
    except HandModelError as e:
        raise ModelFileError(f"{mf.path}: {e}") from e
