"""The gripper designs the simulations build: URDF, finger and actuation of each.

A :class:`GripperDesign` says everything the MuJoCo rig and the data set
(:mod:`handmodel.sim.dataset`) need of a two-finger gripper design: its URDF for a given
finger spacing, its finger as the estimator loads it (its own base frame), the tendon
moment arms and elastic field the rig applies (:class:`Actuation`), and the finger's
size, to scale the objects drawn for it. :data:`GRIPPERS` holds the shipped ones:

* ``"softhand"``: the bundled SoftHand gripper (rolling joints, 9 mm phalanges, the
  :class:`~handmodel.SoftHandLigament` of :data:`handmodel.designs.softhand.DEFAULTS`);
* ``"softhand_long"``: the same with 20 mm phalanges;
* ``"openhand"``: two OpenHand-style pin-joint fingers
  (:func:`handmodel.designs.gripper.openhand_gripper_urdf`; proximal 50 mm, distal
  40 mm), with the linear torsion springs and moment arms of their model file
  ``urdf/openhand_finger.toml`` (:data:`OPENHAND_K`, :data:`OPENHAND_Q0`,
  :data:`OPENHAND_R`, the library's :class:`~handmodel.terms.elastic.LinearSpring`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._data import bundled
from ..designs import gripper as _gripper
from ..designs import softhand
from ..exceptions import ParameterError
from ..model.finger import Finger
from ..terms.elastic import LinearSpring

__all__ = [
    "GRIPPERS",
    "OPENHAND_K",
    "OPENHAND_Q0",
    "OPENHAND_R",
    "Actuation",
    "GripperDesign",
    "gripper_design",
]

#: The OpenHand-style finger's tendon moment arms [m], spring stiffnesses [N m/rad] and
#: rest angles [rad]: those of its model file ``urdf/openhand_finger.toml``.
OPENHAND_R = (0.010, 0.008)
OPENHAND_K = (0.12, 0.08)
OPENHAND_Q0 = (-0.2, -0.1)


@dataclass(frozen=True, eq=False)
class Actuation:
    """A finger's tendon moment arms and elastic field, as the rig applies them.

    The same two things :class:`~handmodel.SoftHandParameters` gives the rig (``r`` and
    ``ligament()``), for any design: the field is the library's own object, so the
    simulation and the estimator use one elastic model.

    Attributes:
        r: (n,) tendon moment arm of each coordinate [m] (generalised force per newton
            of tendon force).
        elastic: The elastic field: any of the library's fields (``torque(q)`` [N m] on
            each coordinate, ``size`` 1 or n), e.g. a
            :class:`~handmodel.terms.elastic.LinearSpring`.

    Raises:
        ParameterError: Moment arms that are not finite, or a field of another size.
    """

    r: tuple[float, ...]
    elastic: Any = field(repr=False)

    def __post_init__(self) -> None:
        r = np.asarray(self.r, float).reshape(-1)
        if r.size == 0 or not np.all(np.isfinite(r)):
            raise ParameterError(f"Actuation.r must be finite moment arms [m], got {self.r!r}")
        object.__setattr__(self, "r", tuple(float(v) for v in r))
        size = getattr(self.elastic, "size", None)
        if not callable(getattr(self.elastic, "torque", None)) or size not in (1, r.size):
            raise ParameterError(
                f"Actuation.elastic must be an elastic field of {r.size} coordinates (one per "
                f"moment arm), got {self.elastic!r}"
            )

    def ligament(self):
        """The elastic field (named as :meth:`SoftHandParameters.ligament`)."""
        return self.elastic


@dataclass(frozen=True)
class GripperDesign:
    """A two-finger gripper design (see the module docstring).

    Attributes:
        name: The design's name (a key of :data:`GRIPPERS`).
        urdf: ``urdf(spacing) -> text``: the gripper with its finger bases ``spacing``
            [m] apart (:func:`handmodel.designs.gripper.two_finger_urdf`).
        finger: ``finger() -> Finger``: one finger as the estimator loads it (base frame
            at its base, palm up).
        actuation: ``actuation() -> params``: the moment arms and elastic field the rig
            applies (``r`` and ``ligament()``).
        thickness: The fingers' size along their palmar normal [m].
        scale: The finger's length relative to the SoftHand finger's [-]: the objects
            drawn for the design are scaled by it.
        forces: Range of the final tendon force drawn per grasp [N].
    """

    name: str
    urdf: Callable[[float], str]
    finger: Callable[[], Finger]
    actuation: Callable[[], Any]
    thickness: float
    scale: float = 1.0
    forces: tuple[float, float] = (3.0, 10.0)

    def __post_init__(self) -> None:
        for key in ("thickness", "scale"):
            v = getattr(self, key)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"GripperDesign.{key} must be > 0, got {v}")
        lo, hi = (float(v) for v in self.forces)
        if not (np.isfinite(hi) and 0 < lo <= hi):
            raise ParameterError(
                f"GripperDesign.forces must be (low, high) with 0 < low <= high [N], got "
                f"{self.forces}"
            )


def _openhand_actuation() -> Actuation:
    """The springs and moment arms of ``urdf/openhand_finger.toml`` (the model file; the
    tests check they agree): ``k = (0.12, 0.08)`` [N m/rad], ``q0 = (-0.2, -0.1)`` [rad],
    ``r = (0.010, 0.008)`` [m]."""
    return Actuation(OPENHAND_R, LinearSpring(OPENHAND_K, OPENHAND_Q0))


def _openhand_finger() -> Finger:
    """``urdf/openhand_finger.urdf`` as its model file loads it (no options)."""
    from ..description import urdf

    robot = urdf.load(bundled("openhand_finger.urdf"))
    return Finger.from_description(robot, name="openhand_finger")


#: The shipped designs (see the module docstring).
GRIPPERS: dict[str, GripperDesign] = {
    "softhand": GripperDesign(
        "softhand",
        lambda spacing: softhand.gripper_urdf(spacing=spacing),
        softhand.finger,
        lambda: softhand.DEFAULTS,
        0.014,
    ),
    "softhand_long": GripperDesign(
        "softhand_long",
        lambda spacing: softhand.gripper_urdf(spacing=spacing, L=0.02),
        lambda: softhand.finger(L=0.02),
        lambda: softhand.DEFAULTS,
        0.014,
    ),
    "openhand": GripperDesign(
        "openhand",
        _gripper.openhand_gripper_urdf,
        _openhand_finger,
        _openhand_actuation,
        _gripper.OPENHAND_THICKNESS,
        # 90 mm long against the SoftHand finger's 66 mm; its springs hold it on its open
        # stop up to 2.4 N of tendon force, so it is driven harder
        scale=1.35,
        forces=(4.0, 12.0),
    ),
}


def gripper_design(name: str) -> GripperDesign:
    """A design of :data:`GRIPPERS` by name.

    Raises:
        ParameterError: An unknown name; the message lists the known ones.
    """
    try:
        return GRIPPERS[name]
    except KeyError:
        raise ParameterError(
            f"unknown design {name!r}; choose one of {', '.join(GRIPPERS)}"
        ) from None
