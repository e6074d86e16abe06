"""The reference kinematics backend: Pinocchio, one sample at a time.

:class:`PinocchioBackend` evaluates a finger's phalanx frames, contact frames, contact
map and gravity with Pinocchio's ``computeJointJacobians`` and
``computeGeneralizedGravity``, looping over the samples. It works for every model
Pinocchio loads; the compiled :class:`~handmodel.model.backends.planar.PlanarChain` is
checked against it. Conventions (frames, units, shapes): :mod:`.base`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...description import urdf as _urdf
from ...description.tree import Phalanx
from ..coupling import Coupling
from ._frames import shift
from .base import ContactProblem


class PinocchioBackend:
    """Phalanx and contact kinematics of a coupled chain by Pinocchio.

    Args:
        robot: The loaded description (its full Pinocchio model).
        coupling: ``q_full = S q + c`` over every model joint.
        phalanges: The phalanges, base to tip: each one's link and parent joint.

    Attributes:
        name: ``"pinocchio"``.
        model: The Pinocchio model (shared with ``robot``).
        data: Pinocchio data owned by this backend.
        coupling: The coupling.
        n: Number of independent coordinates.
        m: Number of phalanges.
        joint_ids: (m,) Pinocchio id of each phalanx's parent joint.
        link_translations: (m, 3) origin of each phalanx link frame in its parent joint
            frame [m].
        link_rotations: (m, 3, 3) orientation of each phalanx link frame in its parent
            joint frame.
        gravity_ok: Always true.
        gravity_reason: Always empty.
    """

    name = "pinocchio"
    gravity_ok = True
    gravity_reason = ""

    def __init__(
        self,
        robot: _urdf.RobotDescription,
        coupling: Coupling,
        phalanges: Sequence[Phalanx],
    ) -> None:
        import pinocchio as pin

        model = robot.model
        placements = [
            model.frames[model.getFrameId(p.link, pin.BODY)].placement for p in phalanges
        ]
        self.model = model
        self.data = model.createData()
        self.coupling = coupling
        self.n = coupling.n
        self.m = len(phalanges)
        self.joint_ids = np.array([model.getJointId(p.joint) for p in phalanges], dtype=int)
        self.link_translations = np.array([M.translation for M in placements], float)
        self.link_rotations = np.array([M.rotation for M in placements], float)
        self.link_translations.setflags(write=False)
        self.link_rotations.setflags(write=False)
        self.joint_ids.setflags(write=False)

    @property
    def S(self) -> np.ndarray:
        """(n_full, n) coupling matrix [rad/rad]."""
        return self.coupling.S

    @property
    def c(self) -> np.ndarray:
        """(n_full,) coupling offsets [rad]."""
        return self.coupling.c

    def __repr__(self) -> str:
        return f"PinocchioBackend(n={self.n}, m={self.m})"

    def _full(self, q: np.ndarray) -> np.ndarray:
        return q @ self.S.T + self.coupling.c

    # ------------------------------------------------------------------ link frames
    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Origins (N, m, 3) [m], rotations (N, m, 3, 3) and Jacobians (N, m, 6, n) of
        the phalanx link frames (see :meth:`.base.KinematicsBackend.kinematics`)."""
        import pinocchio as pin

        full = self._full(q)
        N, m = len(q), self.m
        origins = np.empty((N, m, 3))
        rotations = np.empty((N, m, 3, 3))
        jac = np.empty((N, m, 6, self.n))
        model, data, S = self.model, self.data, self.S
        for s in range(N):
            pin.computeJointJacobians(model, data, full[s])
            for k, jid in enumerate(self.joint_ids):
                M = data.oMi[int(jid)]
                J6 = pin.getJointJacobian(model, data, int(jid), pin.LOCAL_WORLD_ALIGNED)
                J6 = np.asarray(J6).reshape(6, -1) @ S  # (6,) when the model has one joint
                r = M.rotation @ self.link_translations[k]
                origins[s, k] = M.translation + r
                rotations[s, k] = M.rotation @ self.link_rotations[k]
                jac[s, k, :3] = shift(J6, r)
                jac[s, k, 3:] = J6[3:]
        return origins, rotations, jac

    # ------------------------------------------------------------------ contacts
    def contact_frames(
        self, q: np.ndarray, points: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact points (N, m, 3) [m], directions (N, m, 3) and Jacobians
        (N, m, 3, n) [m/rad] for link-frame ``points`` and ``directions`` (m, 3)."""
        origins, rotations, jac = self.kinematics(q)
        r = np.einsum("nkij,kj->nki", rotations, points)
        dirs = np.einsum("nkij,kj->nki", rotations, directions)
        return origins + r, dirs, shift(jac, r)

    def contact_problem(
        self,
        q: np.ndarray,
        points: np.ndarray,
        directions: np.ndarray,
        g: np.ndarray | None = None,
        *,
        frames: bool = True,
    ) -> ContactProblem:
        """The contact map ``A = J_r^T`` (N, n, m) [m] from the contact Jacobians, with
        the contact frames (if ``frames``) and gravity (if ``g`` is given)."""
        pts, dirs, J = self.contact_frames(q, points, directions)
        A = np.einsum("nkc,nkci->nik", dirs, J)
        del J
        G = None if g is None else self.gravity(q, g)
        if not frames:
            return ContactProblem(A, None, None, G)
        return ContactProblem(A, pts, dirs, G)

    # ------------------------------------------------------------------ gravity
    def gravity(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``S^T g_full`` (N, n) [N m] for gravity ``g`` (3,) or (N, 3) [m/s^2]."""
        import pinocchio as pin

        gs = np.broadcast_to(np.asarray(g, float), (len(q), 3))
        full = self._full(q)
        out = np.empty((len(q), self.n))
        model, data, S = self.model, self.data, self.S
        saved = model.gravity.linear.copy()
        try:
            for s in range(len(q)):
                model.gravity.linear = gs[s]
                out[s] = S.T @ pin.computeGeneralizedGravity(model, data, full[s])
        finally:
            model.gravity.linear = saved
        return out
