"""The Pisa/IIT SoftHand finger: bundled URDF, default parameters, and the paper's
hand-derived closed forms (eq. 22-23 and 25), kept independent of the generic path.

Model (paper Sec. VI.A and Fig. 6): each rolling (CORE) joint ``i`` is two revolute
joints about parallel axes, each turned by ``q_i / 2``, joined by a massless virtual link
of length ``D``; each phalanx has length ``L`` from the second axis of its joint to the
first axis of the next (the distal phalanx too, to its tip). In URDF the first half is
the master joint and the second a ``<mimic multiplier="1">`` twin, so the independent
coordinate is the half angle ``h_i = q_i / 2`` and the paper's ``q_i`` is the relative
angle between consecutive phalanges (:meth:`Finger.relative_angles`).

Dimensions, SI: ``D = 0.013 m`` (the fake link between the two halves) and
``L = 0.009 m`` (phalanx between joint axes), read from the published SoftHand
description (CentroEPiaggio ``soft_hand.urdf.xacro``, index finger); each half joint
ranges over ``[0, pi/4]``. Masses: the published masses are hand-scaled by their authors,
so the bundled finger computes them from its primitive geometry (a box of
``(L + D) x 16 x 14 mm``) at the density of solid ABS, 1050 kg/m^3: about 5 g per phalanx.
This is an estimate, not a measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._data import bundled
from .._validation import as_batch
from ..description.tree import serial_chain
from ..exceptions import ParameterError
from ..model.finger import Finger
from ..terms.elastic import SoftHandLigament
from ..terms.transmission import Motor, Transmission
from .gripper import two_finger_urdf
from .planar import planar_finger_urdf

#: Joint limit of each revolute half of a rolling joint [rad].
HALF_JOINT_LIMIT = math.pi / 4

#: The bundled finger's URDF, as shipped in the repository's ``urdf/`` folder.
BUNDLED_URDF = bundled("softhand_finger.urdf")


@dataclass(frozen=True)
class SoftHandParameters:
    """Default parameters of the bundled SoftHand finger, SI units.

    Attributes:
        L: Phalanx length between joint axes [m] (published URDF).
        D: Virtual link length, the rolling joint's gear diameter [m] (published URDF).
        k: Ligament stiffness [N/m]: the paper's identified k = [0.23 0.34 0.26] N/mm
            (printed as "Nmm/rad", see :class:`SoftHandLigament`), times 1e3.
        P: Ligament pre-stretch [-], the paper's identified values.
        R: Envelope radius [m]: half the phalanx width, 8 mm (illustrative; the paper
            does not give it).
        beta: Ligament attachment angle [rad]: 30 deg (illustrative; not in the paper).
        ks: Joint-limit factor sharpness [1/rad] (paper: 80).
        r: Tendon moment arm on each half-angle coordinate [m]: 2 x a 4 mm tendon
            radius (illustrative).
        alpha: Motor constant, tendon force per ampere [N/A] (illustrative).
    """

    L: float = 0.009
    D: float = 0.013
    k: tuple[float, ...] = (230.0, 340.0, 260.0)
    P: tuple[float, ...] = (0.72, 0.51, 0.65)
    R: float = 0.008
    beta: float = math.radians(30.0)
    ks: float = 80.0
    r: tuple[float, ...] = (0.008, 0.008, 0.008)
    alpha: float = 20.0

    def ligament(self) -> SoftHandLigament:
        """The elastic field with these parameters."""
        n = len(self.k)
        return SoftHandLigament(
            k=self.k, P=self.P, R=[self.R] * n, beta=[self.beta] * n, ks=self.ks
        )

    def transmission(self) -> Transmission:
        """The tendon moment arms."""
        return Transmission(self.r)

    def motor(self) -> Motor:
        """The motor model ``f = alpha i``."""
        return Motor(self.alpha)


DEFAULTS = SoftHandParameters()


# ---------------------------------------------------------------------- URDF generator
def finger_urdf(
    phalanges: int = 3,
    L: float | tuple[float, ...] = DEFAULTS.L,
    D: float = DEFAULTS.D,
    *,
    rolling: bool = True,
    width: float = 0.016,
    thickness: float = 0.014,
    density: float = 1050.0,
    name: str = "softhand_finger",
    part_names: tuple[str, ...] | None = None,
    synergy: tuple[str, tuple[float, ...]] | None = None,
) -> str:
    """URDF text of a planar SoftHand-style finger.

    The finger lies along +x of its base link with the flexion axis ``0 -1 0``, so it
    curls toward +z: the palmar side is +z and, with gravity ``(0, 0, -9.81)``, the
    finger lies palm up. Each phalanx is a box; a ``<name>_tip`` link is fixed at the
    distal end. This is :func:`handmodel.designs.planar_finger_urdf` with the SoftHand's
    dimensions and joint limits.

    Args:
        phalanges: Number of phalanges (and joints), >= 1.
        L: Phalanx length(s) between joint axes [m], one value or one per phalanx.
        D: Virtual link length of each rolling joint [m] (ignored if not ``rolling``).
        rolling: Rolling joints (two revolute halves, the second a ``<mimic>``);
            ``False`` gives plain pin joints.
        width: Box size across the flexion plane [m].
        thickness: Box size along the palmar normal [m].
        density: Material density for the masses [kg/m^3].
        name: Robot name and link-name prefix.
        part_names: Phalanx names (default proximal/middle/distal for 3 phalanges,
            else ``phalanx1..``).
        synergy: ``(joint, ratios)``: each joint's first half mimics this synergy joint
            (see :func:`~handmodel.designs.planar.planar_finger_urdf`).

    Raises:
        ParameterError: A non-positive count, length or size.
    """
    if int(phalanges) < 1:
        raise ParameterError(f"phalanges must be >= 1, got {phalanges}")
    lengths = np.broadcast_to(np.asarray(L, dtype=float), (int(phalanges),))
    names = part_names or (
        ("proximal", "middle", "distal")
        if phalanges == 3
        else tuple(f"phalanx{i + 1}" for i in range(phalanges))
    )
    return planar_finger_urdf(
        lengths.tolist(),
        rolling=rolling,
        D=D if rolling else 0.0,
        limits=[(0.0, HALF_JOINT_LIMIT if rolling else 2 * HALF_JOINT_LIMIT)] * int(phalanges),
        width=width,
        thickness=thickness,
        density=density,
        name=name,
        part_names=names,
        synergy=synergy,
    )


def _f(x: float) -> str:
    return f"{x:.9g}"


def finger(phalanges: int = 3, **kwargs) -> Finger:
    """A :class:`Finger` of the bundled SoftHand design, built from :func:`finger_urdf`.

    Args:
        phalanges: Number of phalanges.
        **kwargs: Passed to :func:`finger_urdf` (lengths, ``rolling``, ...).
    """
    from ..description import urdf as _urdf

    robot = _urdf.load(finger_urdf(phalanges, **kwargs), from_string=True)
    return Finger.from_description(robot, name=kwargs.get("name", "softhand_finger"))


# ---------------------------------------------------------------------- closed forms
def closed_form_jacobian(q, L: float = DEFAULTS.L, D: float = DEFAULTS.D) -> np.ndarray:
    """The paper's eq. (22)-(23), with the corrected ``a23``.

    Args:
        q: (3,) or (N, 3) relative joint angles ``q_i`` [rad] (twice the half angles).
        L: Phalanx length [m].
        D: Virtual link length [m].

    Returns:
        (3, 3) or (N, 3, 3) upper-triangular ``J_r^T``: ``[i, j]`` the generalised force
        on rolling joint ``i`` (conjugate to its half angle) per newton of normal force
        at the midpoint of phalanx ``j`` [m].
    """
    arr, single = as_batch(q, 3, "q")
    q1, q2, q3 = arr.T
    c = np.cos
    A = np.zeros((len(arr), 3, 3))
    A[:, 0, 0] = D * c(q1 / 2) + L
    A[:, 0, 1] = D * (c(q2 + q1 / 2) + 2 * c(q2 / 2)) + L * (1 + 2 * c(q2))
    A[:, 0, 2] = D * (c(q2 + q3 + q1 / 2) + 2 * c(q3 + q2 / 2) + 2 * c(q3 / 2)) + L * (
        2 * c(q2 + q3) + 2 * c(q3) + 1
    )
    A[:, 1, 1] = D * c(q2 / 2) + L
    A[:, 1, 2] = D * (c(q3 + q2 / 2) + 2 * c(q3 / 2)) + L * (2 * c(q3) + 1)
    A[:, 2, 2] = D * c(q3 / 2) + L
    return A[0] if single else A


def closed_form_ligament(q, k, P, R, beta, ks: float = 80.0) -> np.ndarray:
    """The paper's eq. (25) as printed, in the relative angles ``q_i``.

    ``4 k R^2 [cos(beta) - cos(beta + q/2) + P] sin(beta + q/2) tanh(ks q/2)`` [N m],
    with k [N/m], R [m], beta [rad], P [-], ks [1/rad]; the generalised force conjugate
    to the half angle ``q_i / 2``.
    """
    q = np.asarray(q, dtype=float)
    k, P, R, beta = (np.asarray(v, dtype=float) for v in (k, P, R, beta))
    h = q / 2
    return (
        4 * k * R**2 * (np.cos(beta) - np.cos(beta + h) + P) * np.sin(beta + h) * np.tanh(ks * h)
    )


# ---------------------------------------------------------------------- gripper
#: Distance between the two finger bases of the bundled gripper [m]: the palmar faces
#: of the extended fingers are then 60.2 mm apart, a 60 mm cylinder's diameter plus
#: 0.1 mm clearance on each side.
GRIPPER_SPACING = 0.0742


def gripper_urdf(
    spacing: float = GRIPPER_SPACING,
    phalanges: int = 3,
    *,
    stagger: float = 0.018,
    name: str = "softhand_gripper",
    palm_thickness: float = 0.01,
    **finger_kwargs,
) -> str:
    """URDF text of the paper's experimental gripper (Sec. VII.A, Fig. 7): two SoftHand
    fingers facing each other, in one flexion plane, on one motor and tendon.

    The root link ``<name>_palm`` has its frame at the middle of the palm: the fingers
    point along +z from bases at ``x = -spacing/2`` (``left``) and ``x = +spacing/2``
    (``right``), with their palmar sides toward each other, so both fingers flex parallel
    to the x-z plane (flexion axes ``+y`` for the left finger, ``-y`` for the right).
    The fingers are staggered along y (left at ``y = -stagger/2``, right at
    ``+stagger/2``) so that, closing on a small object, they pass each other instead of
    meeting tip to tip. With gravity ``(0, 0, -9.81)`` the fingers point up. Each finger is exactly
    :func:`finger_urdf` (links and joints prefixed ``left_`` / ``right_``), fixed to the
    palm; the tendon is not a URDF element (its moment arms are model parameters).

    Args:
        spacing: Distance between the two finger bases along x [m].
        phalanges: Phalanges per finger.
        stagger: Distance between the two fingers' flexion planes along y [m]; 0 puts
            them in one plane.
        name: Robot name.
        palm_thickness: Palm box size along z [m] (the palm lies below z = 0).
        **finger_kwargs: Passed to :func:`finger_urdf` (``L``, ``D``, ``width``, ...).

    Raises:
        ParameterError: A non-positive spacing or palm size, or fingers wider (along
            their palmar normal) than the spacing.
    """
    _check_finger_options(finger_kwargs)
    return two_finger_urdf(
        lambda side: finger_urdf(phalanges, name=side, **finger_kwargs),
        spacing,
        thickness=float(finger_kwargs.get("thickness", 0.014)),
        width=float(finger_kwargs.get("width", 0.016)),
        stagger=stagger,
        name=name,
        palm_thickness=palm_thickness,
        generator="handmodel.designs.softhand.gripper_urdf",
    )


def _check_finger_options(finger_kwargs) -> None:
    """The finger options the gripper sets itself are not the caller's."""
    for key in ("name", "rolling"):
        if key in finger_kwargs:
            raise ParameterError(f"gripper_urdf sets the fingers' {key!r} itself; drop it")


def gripper_finger_chain(robot, side: str) -> list[str]:
    """The movable joints (masters and mimic halves) of one gripper finger, base to tip.

    Args:
        robot: A :class:`~handmodel.description.urdf.RobotDescription` of :func:`gripper_urdf`.
        side: ``"left"`` or ``"right"``.

    Raises:
        ParameterError: ``side`` is neither.
    """
    if side not in ("left", "right"):
        raise ParameterError(f"side must be 'left' or 'right', got {side!r}")
    return serial_chain(robot, f"{side}_base")
