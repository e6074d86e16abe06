"""Private: a finger's kinematics, contact map and gravity, evaluated through its backend.

:class:`FingerKinematics` holds the evaluations :class:`~handmodel.Finger` offers, each
through the backend a call's ``backend=`` keyword names (``"auto"``, ``"planar"`` or
``"pinocchio"``; see :meth:`FingerKinematics.kinematics`). Frames, units and signs are
those of :mod:`handmodel.model.finger`: the base frame is the URDF root link's, ``q`` the
independent coordinates [rad], ``J_r^T`` the paper's eq. (22), gravity with Pinocchio's
sign.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Protocol

import numpy as np

from .._validation import as_batch, as_vectors
from .backends._frames import shift
from .backends.base import ContactProblem, KinematicsBackend
from .backends.pinocchio import PinocchioBackend


class _Evaluated(Protocol):
    """What the evaluations read of a finger."""

    model: Any
    reference: PinocchioBackend
    _contact_points: np.ndarray
    _contact_directions: np.ndarray

    @property
    def n(self) -> int: ...

    def _select(self, backend: str, gravity: bool = False) -> KinematicsBackend: ...

    def phalanx_index(self, phalanx: int | str) -> int: ...

    def kinematics(
        self, q, *, backend: str = "auto"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def contact_frames(
        self, q, *, backend: str = "auto"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


class FingerKinematics:
    """The evaluations of a :class:`~handmodel.Finger` (its base class): link frames,
    contact frames, the contact map ``J_r^T`` and gravity, batched over postures."""

    def kinematics(
        self: _Evaluated, q, *, backend: str = "auto"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Placement and reduced Jacobian of every phalanx link frame.

        Args:
            q: (n,) or (N, n) coordinates [rad].
            backend: ``"auto"`` (default): :attr:`backend`, the vectorised planar
                evaluation compiled from the Pinocchio model at construction, or the
                per-sample Pinocchio loop where the model could not be compiled;
                ``"planar"`` or ``"pinocchio"`` to force one (the results agree to
                round-off).

        Returns:
            origins: (N, m, 3) link frame origins in the base frame [m].
            rotations: (N, m, 3, 3) link frame orientations in the base frame.
            jacobians: (N, m, 6, n) reduced Jacobians of the link frame origins, linear
                rows first, expressed in the base frame (Pinocchio's
                ``LOCAL_WORLD_ALIGNED``) [m/rad; rad/rad]. Always batched.

        Raises:
            FingerError: ``backend="planar"`` for a finger that has no compiled model.
        """
        arr, _ = as_batch(q, self.n, "q")
        return self._select(backend).kinematics(arr)

    def point_jacobian(
        self: _Evaluated, q, phalanx: int | str, point
    ) -> tuple[np.ndarray, np.ndarray]:
        """Position and reduced translational Jacobian of a point fixed to a phalanx.

        Args:
            q: (n,) or (N, n) coordinates [rad].
            phalanx: Index or link name.
            point: (3,) or (N, 3) point in the phalanx link frame [m].

        Returns:
            positions: (N, 3) in the base frame [m]; jacobians: (N, 3, n) [m/rad].
        """
        k = self.phalanx_index(phalanx)
        origins, rotations, jac = self.kinematics(q)
        pts = as_vectors(point, len(origins), "point")
        r = np.einsum("nij,nj->ni", rotations[:, k], pts)
        return origins[:, k] + r, shift(jac[:, k], r)

    def contact_frames(
        self: _Evaluated, q, *, backend: str = "auto"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact points, directions and their translational Jacobians.

        Args:
            q: (n,) or (N, n) coordinates [rad].
            backend: ``"auto"``, ``"planar"`` or ``"pinocchio"`` (see :meth:`kinematics`).

        Returns:
            points: (N, m, 3) in the base frame [m].
            directions: (N, m, 3) unit contact directions in the base frame.
            jacobians: (N, m, 3, n) reduced Jacobians of the contact points [m/rad].
        """
        arr, _ = as_batch(q, self.n, "q")
        return self._select(backend).contact_frames(
            arr, self._contact_points, self._contact_directions
        )

    def contact_points(self: _Evaluated, q) -> np.ndarray:
        """(m, 3) or (N, m, 3) contact points in the base frame [m]."""
        _, single = as_batch(q, self.n, "q")
        p, _, _ = self.contact_frames(q)
        return p[0] if single else p

    def contact_directions(self: _Evaluated, q) -> np.ndarray:
        """(m, 3) or (N, m, 3) unit contact directions in the base frame."""
        _, single = as_batch(q, self.n, "q")
        _, d, _ = self.contact_frames(q)
        return d[0] if single else d

    def reduced_jacobian(self: _Evaluated, q, *, backend: str = "auto") -> np.ndarray:
        """The contact map ``J_r^T`` of the paper's eq. (22), computed generically.

        ``[i, j]`` is the generalised force on coordinate ``i`` per newton that phalanx
        ``j`` exerts on the object at its contact point along its contact direction
        [N m/N = m]: ``n_j^T J_j(q) S``, with ``J_j`` the Jacobian of the contact point.

        Args:
            q: (n,) or (N, n) coordinates [rad].
            backend: ``"auto"``, ``"planar"`` or ``"pinocchio"`` (see :meth:`kinematics`).

        Returns:
            (n, m), or (N, n, m) for batched ``q``.
        """
        arr, single = as_batch(q, self.n, "q")
        problem = self._select(backend).contact_problem(
            arr, self._contact_points, self._contact_directions, frames=False
        )
        return problem.A[0] if single else problem.A

    def contact_problem(self: _Evaluated, q, g=None, *, backend: str = "auto") -> ContactProblem:
        """The contact map ``J_r^T``, the contact frames and gravity, in one evaluation.

        What an estimator needs to assemble ``J_r^T lambda = r f - E(q) - G(q)``; the
        compiled planar chain computes it without forming the (N, m, 3, n) contact
        Jacobians.

        Args:
            q: (n,) or (N, n) coordinates [rad].
            g: Gravity acceleration in the base frame [m/s^2], (3,) or (N, 3);
                ``None``: no gravity term.
            backend: ``"auto"``, ``"planar"`` or ``"pinocchio"`` (see :meth:`kinematics`);
                with ``"auto"``, gravity comes from :attr:`reference` when the planar
                chain has no compiled gravity.

        Returns:
            A :class:`~handmodel.model.backends.base.ContactProblem`: ``A`` (N, n, m)
            [m], ``points`` and ``directions`` (N, m, 3) in the base frame [m],
            ``gravity`` (N, n) [N m] or ``None``. Always batched.

        Raises:
            InputError: Wrong shapes, or NaN/inf in ``q`` or ``g``.
            FingerError: ``backend="planar"`` for a finger that has no compiled model
                (or, with ``g``, no compiled gravity).
        """
        arr, _ = as_batch(q, self.n, "q")
        points, directions = self._contact_points, self._contact_directions
        if g is None:
            return self._select(backend).contact_problem(arr, points, directions)
        gs = _gravity_vectors(g, len(arr))
        chosen = self._select(backend)
        if chosen.gravity_ok:
            return chosen.contact_problem(arr, points, directions, gs)
        weight = self._select(backend, gravity=True)
        problem = chosen.contact_problem(arr, points, directions)
        return replace(problem, gravity=weight.gravity(arr, gs))

    def gravity(self: _Evaluated, q, g=(0.0, 0.0, -9.81), *, backend: str = "auto") -> np.ndarray:
        """Generalised gravity ``G(q) = S^T g_full(q)`` [N m].

        Args:
            q: (n,) or (N, n) coordinates [rad].
            g: Gravity acceleration in the base frame [m/s^2], (3,) or (N, 3).
            backend: ``"auto"``, ``"planar"`` or ``"pinocchio"`` (see :meth:`kinematics`);
                the planar evaluation sums ``-m_b J_com,b^T g`` over the bodies.

        Returns:
            (n,) or (N, n): the generalised force the actuation must supply to hold the
            posture against gravity (Pinocchio's sign; it enters the balance as
            ``r f - E(q) - G(q)``).
        """
        arr, single = as_batch(q, self.n, "q")
        gs = _gravity_vectors(g, len(arr))
        out = self._select(backend, gravity=True).gravity(arr, gs)
        return out[0] if single else out

    @property
    def masses(self: _Evaluated) -> np.ndarray:
        """(m,) mass of each phalanx body [kg] (Pinocchio's, fixed children merged)."""
        return np.array([self.model.inertias[int(j)].mass for j in self.reference.joint_ids])


def _gravity_vectors(g, count: int) -> np.ndarray:
    """Validated gravity: (3,) for one vector, else (count, 3) [m/s^2]."""
    if np.ndim(g) == 1:
        return as_batch(g, 3, "g")[0][0]
    return as_vectors(g, count, "g")
