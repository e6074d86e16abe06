"""Truth cases for the relaxed estimators, built independently of handmodel.estimation.relaxed.

Torques are assembled point by point with :meth:`Finger.point_jacobian`:
``tau = sum_j J_j(q)^T F_j`` for the force ``F_j`` phalanx ``j`` exerts on the object
at a point on its palmar face (a box of the bundled finger: height 7 mm, from the joint
axis to the next axis or the tip).
"""

from __future__ import annotations

import numpy as np

import handmodel as hm

HEIGHT = 0.007  # palmar face of the bundled finger's boxes above the phalanx axis [m]


def face_point(finger: hm.Finger, k: int, u: float) -> np.ndarray:
    """Point at fraction ``u`` of phalanx ``k``'s palmar face, link frame [m]."""
    p = finger.phalanx_info[k]
    return p.start + u * p.length * p.direction + HEIGHT * p.normal


def torques(finger: hm.Finger, q: np.ndarray, normal, tangential, u):
    """``tau`` (n,) and the force vectors (m, 3) in the base frame for one posture.

    Args:
        normal, tangential: (m,) force components of each phalanx on the object [N],
            along the palmar normal and along the phalanx (toward its tip).
        u: (m,) positions on the palmar faces.
    """
    tau = np.zeros(finger.n)
    vectors = np.zeros((finger.m, 3))
    _, rotations, _ = finger.kinematics(q)
    for k, p in enumerate(finger.phalanx_info):
        R = rotations[0, k]
        F = normal[k] * (R @ p.normal) + tangential[k] * (R @ p.direction)
        _, J = finger.point_jacobian(q, k, face_point(finger, k, u[k]))
        tau += J[0].T @ F
        vectors[k] = F
    return tau, vectors
