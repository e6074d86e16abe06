"""What a MuJoCo grasp run records, and the generalised balance that checks it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...description import urdf
from ...designs import softhand
from ...exceptions import InputError, ParameterError
from ...model.finger import Finger
from ...model.hand import Hand
from ..grippers import Actuation
from .objects import SIDES, GraspObject, SimSettings


# ---------------------------------------------------------------------- record
@dataclass(frozen=True)
class GraspRecord:
    """What a grasp simulation recorded; ``T`` samples, fingers in :data:`SIDES` order.

    Frames: every vector is in the palm frame (the URDF root, MuJoCo's world) [m], [N].

    Attributes:
        object: The grasped object, or ``None`` for the free closure.
        settings: The simulation settings.
        params: The elastic field and tendon moment arms the simulation applied.
        phalanges: ``(side, link names)`` per finger.
        urdf: The gripper's URDF text the simulation was built from.
        time: (T,) [s].
        f: (T,) tendon force, MuJoCo's actuator force [N].
        q: (T, 2, n) half angles, the mean of each rolling joint's two halves [rad]: the
            half of the relative phalanx angle that IMUs measure.
        qpos: (T, nq) every MuJoCo joint angle [rad], in ``joint_names`` order.
        joint_names: MuJoCo's joint names (the URDF's).
        force: (T, 2, m, 3) total force each phalanx exerts on what it touches (the
            object, or a phalanx of the other finger) [N]; the reaction on the phalanx
            is its opposite; zero without contact.
        point: (T, 2, m, 3) point of application: the force-weighted mean of the contact
            points [m]; NaN without contact.
        moment: (T, 2, m, 3) moment about ``point`` of the phalanx's contact forces on
            the object [N m] (nonzero only with several non-parallel contacts).
        contacts: (T, 2, m) number of MuJoCo contacts.
        penetration: (T,) deepest contact penetration [m].
        equality_error: (T,) largest ``|q_mimic - q_master|`` [rad].
        limit_active: (T,) a joint limit constraint is active.
        speed: (T,) largest joint speed [rad/s].
    """

    object: GraspObject | None
    settings: SimSettings
    params: softhand.SoftHandParameters | Actuation
    phalanges: tuple[tuple[str, tuple[str, ...]], ...]
    urdf: str
    time: np.ndarray
    f: np.ndarray
    q: np.ndarray
    qpos: np.ndarray
    joint_names: tuple[str, ...]
    force: np.ndarray
    point: np.ndarray
    moment: np.ndarray
    contacts: np.ndarray
    penetration: np.ndarray
    equality_error: np.ndarray
    limit_active: np.ndarray
    speed: np.ndarray

    @property
    def name(self) -> str:
        """The object's name, or ``"free"``."""
        return "free" if self.object is None else self.object.name

    def __len__(self) -> int:
        return len(self.time)

    @property
    def at_rest(self) -> bool:
        """Whether the last sample is at rest: its largest joint speed is below the
        settings' ``rest_speed``."""
        return bool(self.speed[-1] < self.settings.rest_speed)

    @property
    def hold(self) -> np.ndarray:
        """(T,) bool: the samples of the hold, after the ramp (the force constant)."""
        return self.time >= self.settings.ramp_time - 1e-12

    def limit_margin(self, sample: int = -1) -> np.ndarray:
        """(2, n) distance of each coordinate to its nearer joint limit at a sample, in
        relative phalanx angle (twice the half angle) [rad]; negative past a limit."""
        margin = np.empty_like(self.q[sample])
        for s_i, fg in enumerate(self.fingers().values()):
            h = self.q[sample, s_i]
            margin[s_i] = 2 * np.minimum(h - np.asarray(fg.lower), np.asarray(fg.upper) - h)
        return margin

    def fingers(self) -> dict[str, Finger]:
        """``{side: Finger}`` built from the record's URDF (palm as base frame)."""
        return gripper_fingers(urdf.load(self.urdf, from_string=True))

    def balance(self, side: str, sample: int = -1) -> np.ndarray:
        """The library's balance with the true contact forces, (n,) [N m]; see
        :func:`generalized_balance`."""
        return generalized_balance(self, side, sample=sample)

    def is_balanced(self, tol: float = 1e-3, sample: int = -1) -> bool:
        """Whether the balance closes on both fingers to ``tol`` relative to ``|r f|``
        (meaningful at rest: the balance omits inertia and damping)."""
        rf = float(np.linalg.norm(np.asarray(self.params.r) * self.f[sample]))
        return all(
            np.linalg.norm(self.balance(side, sample)) <= tol * max(rf, 1e-300) for side in SIDES
        )


def gripper_fingers(robot: urdf.RobotDescription) -> dict[str, Finger]:
    """``{side: Finger}`` of a gripper URDF, in :data:`SIDES` order, each with the palm
    as base frame: the fingers :class:`~handmodel.Hand` finds leaving the palm.

    Raises:
        ParameterError: The URDF's fingers are not exactly ``left`` and ``right``.
    """
    fingers = Hand.from_description(robot).fingers
    if sorted(fingers) != sorted(SIDES):
        raise ParameterError(
            f"the gripper must have the fingers {', '.join(SIDES)} leaving its palm, found "
            f"{', '.join(fingers) or 'none'}; name each finger's joints <side>_<phalanx>_joint "
            "(as softhand.gripper_urdf does)"
        )
    return {side: fingers[side] for side in SIDES}


# ---------------------------------------------------------------------- model checks
def generalized_balance(
    record: GraspRecord,
    side: str,
    params: softhand.SoftHandParameters | Actuation | None = None,
    finger: Finger | None = None,
    sample: int = -1,
) -> np.ndarray:
    """The library's balance at one recorded sample, with the TRUE contact forces:
    ``r f - E(q) - G(q) - sum_j (J_j(p_j)^T F_j + J_w,j^T M_j)`` [N m], (n,).

    ``J_j`` is the translational Jacobian of the recorded contact point on phalanx ``j``
    (:meth:`Finger.point_jacobian`), ``J_w,j`` its rotational Jacobian; ``params``
    defaults to the simulation's. Zero when the simulation and the model agree (at rest).

    Raises:
        InputError: ``side`` is not one of :data:`SIDES`.
    """
    if side not in SIDES:
        raise InputError(f"side must be one of {SIDES}, got {side!r}", "side")
    s_i = SIDES.index(side)
    params = params or record.params
    if finger is None:
        finger = record.fingers()[side]
    q = record.q[sample, s_i]
    f = record.f[sample]
    tau = np.asarray(params.r) * f - params.ligament().torque(q)
    tau = tau - finger.gravity(q, record.settings.gravity)
    origins, rotations, jac = finger.kinematics(q)
    for j in range(finger.m):
        F = record.force[sample, s_i, j]
        if not np.any(F):
            continue
        p_world = record.point[sample, s_i, j]
        p_local = rotations[0, j].T @ (p_world - origins[0, j])
        _, J = finger.point_jacobian(q, j, p_local)
        tau = tau - J[0].T @ F - jac[0, j, 3:].T @ record.moment[sample, s_i, j]
    return tau
