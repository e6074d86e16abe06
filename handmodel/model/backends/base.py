"""The kinematics backend protocol: what a finger asks of the code that evaluates it.

A backend evaluates one finger's phalanx frames, contact frames, contact map and
gravity for a batch of postures. Every implementation takes already validated arrays
(the :class:`~handmodel.Finger` validates user input) and returns batched arrays:

* ``q``: (N, n) independent coordinates [rad];
* ``points``: (m, 3) contact points, each in its phalanx link frame [m];
* ``directions``: (m, 3) unit contact directions, each in its phalanx link frame;
* ``g``: gravity acceleration in the base frame [m/s^2], (3,) for every sample or
  (N, 3) one per sample.

Every output is expressed in the *base frame* (the frame of the URDF's root link).
Jacobians are reduced (``J_full S``, per independent coordinate) and expressed in the
base frame (Pinocchio's ``LOCAL_WORLD_ALIGNED``). Gravity has Pinocchio's sign: the
generalised force the actuation must supply to hold the posture, ``S^T g_full`` [N m].

Implementations: :class:`~handmodel.model.backends.pinocchio.PinocchioBackend` (the
reference, one sample at a time) and :class:`~handmodel.model.backends.planar.PlanarChain`
(compiled once, vectorised over samples, checked against the reference).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ...exceptions import InputError


@dataclass(frozen=True)
class ContactProblem:
    """The contact map of a batch of postures, with the contact frames and gravity.

    Attributes:
        A: (N, n, m) contact map ``J_r^T`` [m]: ``A[s, i, k]`` is the generalised force
            on coordinate ``i`` per newton that phalanx ``k`` exerts on the object along
            its contact direction (the paper's eq. (22)).
        points: (N, m, 3) contact points in the base frame [m], or ``None`` when the
            frames were not asked for.
        directions: (N, m, 3) unit contact directions in the base frame, or ``None``
            when the frames were not asked for.
        gravity: (N, n) generalised gravity ``S^T g_full`` [N m] (Pinocchio's sign), or
            ``None`` when no gravity was given.

    Raises:
        InputError: The arrays do not have matching shapes.
    """

    A: np.ndarray
    points: np.ndarray | None = None
    directions: np.ndarray | None = None
    gravity: np.ndarray | None = None

    def __post_init__(self) -> None:
        A = np.asarray(self.A)
        if A.ndim != 3:
            raise InputError(f"A must have shape (N, n, m), got {A.shape}", "A")
        N, n, m = A.shape
        for name, shape in (
            ("points", (N, m, 3)),
            ("directions", (N, m, 3)),
            ("gravity", (N, n)),
        ):
            value = getattr(self, name)
            if value is not None and np.shape(value) != shape:
                raise InputError(
                    f"{name} must have shape {shape} to match A {A.shape}, got {np.shape(value)}",
                    name,
                )

    @property
    def frames(self) -> bool:
        """Whether the contact points and directions are included."""
        return self.points is not None


@runtime_checkable
class KinematicsBackend(Protocol):
    """How a finger's kinematics, contact map and gravity are evaluated.

    Attributes:
        name: Short identifier (``"pinocchio"``, ``"planar"``), the value of the
            ``backend=`` keyword of :class:`~handmodel.Finger` that selects it.
        n: Number of independent coordinates.
        m: Number of phalanges (link frames of interest).
        gravity_ok: Whether :meth:`gravity` (and ``g`` in :meth:`contact_problem`) is
            available.
        gravity_reason: Why not, when ``gravity_ok`` is false (else empty).
    """

    name: str
    n: int
    m: int
    gravity_ok: bool
    gravity_reason: str

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Placement and reduced Jacobian of every phalanx link frame.

        Args:
            q: (N, n) coordinates [rad].

        Returns:
            origins: (N, m, 3) link frame origins [m].
            rotations: (N, m, 3, 3) link frame orientations.
            jacobians: (N, m, 6, n) Jacobians of the link frame origins, linear rows
                first [m/rad; rad/rad].
        """
        ...

    def contact_frames(
        self, q: np.ndarray, points: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact points, directions and their translational Jacobians.

        Args:
            q: (N, n) coordinates [rad].
            points: (m, 3) contact points in their link frames [m].
            directions: (m, 3) unit contact directions in their link frames.

        Returns:
            points: (N, m, 3) [m]; directions: (N, m, 3); jacobians: (N, m, 3, n)
            [m/rad].
        """
        ...

    def contact_problem(
        self,
        q: np.ndarray,
        points: np.ndarray,
        directions: np.ndarray,
        g: np.ndarray | None = None,
        *,
        frames: bool = True,
    ) -> ContactProblem:
        """The contact map ``J_r^T``, with the contact frames and gravity.

        Args:
            q: (N, n) coordinates [rad].
            points: (m, 3) contact points in their link frames [m].
            directions: (m, 3) unit contact directions in their link frames.
            g: (3,) or (N, 3) gravity [m/s^2]; ``None``: no gravity term.
            frames: Include the contact points and directions.
        """
        ...

    def gravity(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Generalised gravity ``S^T g_full`` (N, n) [N m] for (3,) or (N, 3) ``g``."""
        ...
