"""Vectorised kinematics and gravity of a planar chain, compiled once from its Pinocchio model.

For a finger whose moving joints all turn about axes parallel to one base-frame unit
vector ``z`` (the flexion axis), every body rotates about ``z`` by a signed sum of joint
angles, so its orientation and position are trigonometric polynomials of the
coordinates. Write ``q_full = S q + c`` (the coupling) and take the *reference* posture
``q = 0`` (every joint at its offset ``c``, locked joints included). By induction over
the kinematic tree, with ``R_j^0`` and ``p_j^0`` the world placement of joint frame
``j`` in the reference posture, ``s_j = +-1`` the sign of its world axis along ``z``
and ``p(j)`` its parent:

* ``R_j(q) = Rot(z, phi_j) R_j^0`` with ``phi_j = phi_p(j) + s_j S_j q`` (``S_j`` the
  joint's row of ``S``; zero for a locked joint), a linear function ``Phi_j q``;
* ``p_j(q) = p_p(j)(q) + Rot(z, phi_p(j)) (p_j^0 - p_p(j)^0)``, because a joint does not
  move its own origin;
* a point fixed to body ``j`` at ``r`` in its joint frame is
  ``p_j(q) + Rot(z, phi_j) R_j^0 r``.

Fixed joints, fixed rotations and offsets of the joint frames, locked joints about any
axis, mimic multipliers and offsets all enter only ``R_j^0``, ``p_j^0`` and ``Phi_j``.
With ``Rot(z, phi) v = cos(phi) v_perp + sin(phi) z x v + (v . z) z``, every position,
rotation matrix and Jacobian (``d/dq cos(phi) = -sin(phi) Phi``, ...) is linear in the
feature vector ``F = [1, cos(phi_1..L), sin(phi_1..L)]`` over the ``L`` distinct angle
rows: evaluating N samples is one small matrix product per output, done in chunks so
the working memory does not grow with N.

Gravity is the virtual work of the body weights: ``g_full = -sum_b m_b J_com,b^T g``
(Pinocchio's ``computeGeneralizedGravity`` sign), and ``S^T g_full`` is linear in ``F``
as well (``Phi`` already contains ``S``).

A model that does not fit (a moving joint not parallel to ``z``, a joint that is not a
one-degree-of-freedom revolute joint about its frame origin) is not compiled; the
:class:`~handmodel.Finger` then uses the
:class:`~handmodel.model.backends.pinocchio.PinocchioBackend`. :func:`compile_planar`
builds a chain from that reference backend and checks it against it at a few postures
before it is used. The features are built by :mod:`._features` (angle addition), the
gravity term accumulated by :mod:`._gravity`. Conventions (frames, units, shapes):
:mod:`.base`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ...description.precision import AXIS_TOL_CEILING
from ...exceptions import FingerError
from ._compile import AXIS_TOL, ChainTerms, NotCompilable, chain_terms, rotation_term
from ._features import Features
from ._gravity import Gravity
from .base import ContactProblem

if TYPE_CHECKING:
    from .pinocchio import PinocchioBackend

__all__ = [
    "AXIS_TOL",
    "CHECK_TOL",
    "CHUNK",
    "NotCompilable",
    "PlanarChain",
    "admitted_error",
    "compile_chain",
    "compile_planar",
]

#: Samples evaluated per matrix product: bounds the working memory (about
#: ``CHUNK * (1 + 2 L)`` floats for the features plus one chunk of each output).
CHUNK = 4096

#: Agreement with Pinocchio required at compile time (absolute, in m, rad and N m per
#: unit of the model's scale), for axes exactly parallel. A chain compiled with an axis
#: tolerance ``delta`` (a file's rounding) is allowed ``delta * travel`` more, per unit
#: of scale: a joint turned about ``z`` instead of its axis ``delta`` away moves a point
#: by at most ``delta |angle| r`` (see :func:`admitted_error`).
CHECK_TOL = 1e-9


class PlanarChain:
    """A planar kinematic tree as coefficient matrices over trigonometric features: a
    :class:`~handmodel.model.backends.base.KinematicsBackend`.

    Built by :func:`compile_planar` (checked against Pinocchio) or :func:`compile_chain`
    (unchecked); all arrays are in the base frame, SI units.

    Args:
        terms: The compiled coefficients.

    Attributes:
        name: ``"planar"``.
        n: Number of independent coordinates.
        m: Number of phalanges (link frames of interest).
        L: Number of levels; ``K = 1 + 2 L`` features.
        levels: (L, n) rows ``Phi``: the distinct non-zero rotation angles of the bodies
            about ``z`` as linear functions of ``q`` [rad/rad].
        parents: Per level, the level of the body it turns from (0: the base).
        increments: (I, n) the distinct rows ``Phi_level - Phi_parent``; the features
            are built from their cosines and sines by angle addition.
        axis: (3,) unit flexion axis ``z``.
        plane: (3, 2) orthonormal basis of the plane normal to ``z``.
        gravity_ok: Every body whose weight depends on ``q`` is compiled.
        gravity_reason: Why not, when ``gravity_ok`` is false.
        axis_tolerance: The axis tolerance it was compiled with [rad] (joint axes that
            far from ``z`` are turned about ``z``).
        check_error: ``{"origins" | "rotations" | "jacobians" | "gravity": error}``, the
            largest difference from Pinocchio measured at compile time (postures within
            +-1 rad) [m, -, m/rad, N m]; empty for an unchecked chain.
        admitted: The bound that check enforced on the frame origins [m] (the linear
            Jacobian rows [m/rad] obey it as well: contact points and the contact map
            ``A`` differ from Pinocchio's by at most this within +-1 rad); rotations
            and angular rows are held to it with a reach of 1 m
            (:func:`admitted_error`); ``nan`` for an unchecked chain.
    """

    name = "planar"

    def __init__(self, terms: ChainTerms) -> None:
        self.terms = terms
        # Each level is its parent level turned by an increment Phi_l - Phi_parent: the
        # features are built by angle addition (see _features).
        self._features = Features(terms.levels, terms.parents)
        self.levels, self.parents = self._features.levels, self._features.parents
        self.n, self.L, self.K = self._features.n, self._features.L, self._features.K
        self.increments = self._inc = self._features.increments
        self._steps = self._features.steps
        self.axis = terms.axis
        self.plane = terms.plane  # (3, 2)
        self.gravity_ok = terms.gravity is not None
        self.gravity_reason = terms.gravity_reason
        self.axis_tolerance = 0.0
        self.check_error: dict[str, float] = {}
        self.admitted = float("nan")
        # links: dicts with 'pos' (K,3), 'jac' (K,3,n), 'rot' (K,3,3), 'level', 'R0'
        # (3,3), 'phi' (n,) ... for each phalanx link frame (see _compile._link_terms)
        self._links = terms.links
        self.m = len(terms.links)
        self._M_origin, self._M_rot, self._M_jac = self._frame_matrices()
        self._G = terms.gravity  # (K, 3, n): g_reduced = einsum("kcn,c", G, g) . F
        self._contact_cache: tuple | None = None
        self._combined: dict = {}  # combined coefficient matrices of contact_problem
        self._gravity_maps: dict = {}  # gravity maps folded with one g vector

    def _frame_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, 3 m), (K, 9 m), (K, 6 m n) coefficients of the link frames."""
        links, m, n, K = self._links, self.m, self.n, self.K
        origin = np.ascontiguousarray(
            np.stack([lk["pos"] for lk in links], axis=1).reshape(K, m * 3)
        )
        rot = np.ascontiguousarray(np.stack([lk["rot"] for lk in links], axis=1).reshape(K, m * 9))
        jac = np.zeros((K, m, 6, n))
        for k, lk in enumerate(links):
            jac[:, k, :3, :] = lk["jac"]
            jac[0, k, 3:, :] = np.outer(self.axis, lk["phi"])
        return origin, rot, np.ascontiguousarray(jac.reshape(K, m * 6 * n))

    def without_gravity(self, reason: str) -> PlanarChain:
        """The same chain with its gravity map switched off (``gravity_ok`` false)."""
        out = PlanarChain(replace(self.terms, gravity=None, gravity_reason=reason))
        out.axis_tolerance, out.admitted = self.axis_tolerance, self.admitted
        out.check_error = dict(self.check_error)
        return out

    def __repr__(self) -> str:
        return f"PlanarChain(n={self.n}, m={self.m}, L={self.L}, gravity_ok={self.gravity_ok})"

    # ------------------------------------------------------------------ features
    def features(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(K, C) features ``[1, cos(Phi q), sin(Phi q)]`` of a (C, n) chunk, feature-major
        (use its transpose as the (C, K) left factor of the coefficient matrices)."""
        return self._features(q, out)

    def _chunks(self, N: int):
        for s in range(0, N, CHUNK):
            yield s, min(N, s + CHUNK)

    # ------------------------------------------------------------------ link frames
    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Origins (N, m, 3) [m], rotations (N, m, 3, 3) and Jacobians (N, m, 6, n) of
        the phalanx link frames for coordinates ``q`` (N, n) [rad] (see
        :meth:`.base.KinematicsBackend.kinematics`)."""
        N, m, n = len(q), self.m, self.n
        origins = np.empty((N, m, 3))
        rotations = np.empty((N, m, 3, 3))
        jac = np.empty((N, m, 6, n))
        o2, r2, j2 = origins.reshape(N, -1), rotations.reshape(N, -1), jac.reshape(N, -1)
        F = None
        for s, e in self._chunks(N):
            F = self.features(q[s:e], F)
            f = F.T
            np.dot(f, self._M_origin, out=o2[s:e])
            np.dot(f, self._M_rot, out=r2[s:e])
            np.dot(f, self._M_jac, out=j2[s:e])
        return origins, rotations, jac

    # ------------------------------------------------------------------ contacts
    def contact_matrices(self, points: np.ndarray, directions: np.ndarray) -> dict:
        """Coefficient matrices of the contact points (link-frame ``points`` (m, 3) [m])
        and directions (m, 3), cached for the last pair given."""
        key = (points.tobytes(), directions.tobytes())
        cached = self._contact_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        self._combined.clear()  # built from the previous contacts' matrices
        m, n, K = self.m, self.n, self.K
        P = np.zeros((K, m, 3))
        D = np.zeros((K, m, 3))
        J = np.zeros((K, m, 3, n))
        for k, lk in enumerate(self._links):
            r = lk["t_link"] + lk["R_link"] @ points[k]
            pos, jac = rotation_term(lk["level"], lk["R0"] @ r, lk["phi"], self.L, self.axis)
            P[:, k] = lk["base_pos"] + pos
            J[:, k] = lk["base_jac"] + jac
            D[:, k] = lk["rot"] @ directions[k]
        E = self.plane
        # in-plane components, laid out so that A[:, i, k] = sum_d J2[d, i, k] D2[d, i, k]
        # (the direction repeated for every coordinate i: two products of (C, n m) blocks)
        D2 = np.broadcast_to(np.einsum("kmc,cd->kdm", D, E)[:, :, None, :], (K, 2, n, m))
        J2 = np.einsum("kmci,cd->kdim", J, E)
        mats = {
            "points": np.ascontiguousarray(P.reshape(K, m * 3)),
            "directions": np.ascontiguousarray(D.reshape(K, m * 3)),
            "jacobians": np.ascontiguousarray(J.reshape(K, m * 3 * n)),
            "A": np.ascontiguousarray(
                np.concatenate([J2.reshape(K, 2 * n * m), D2.reshape(K, 2 * n * m)], axis=1)
            ),
            # structural non-zeros of the contact map: coordinate i moves contact k
            "pattern": np.any(J != 0, axis=(0, 2)).T,
        }
        self._contact_cache = (key, mats)
        return mats

    def contact_frames(
        self, q: np.ndarray, points: np.ndarray, directions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact points (N, m, 3) [m], directions (N, m, 3) and Jacobians
        (N, m, 3, n) [m/rad] for link-frame ``points`` and ``directions`` (m, 3)."""
        mats = self.contact_matrices(points, directions)
        N, m, n = len(q), self.m, self.n
        pts = np.empty((N, m, 3))
        dirs = np.empty((N, m, 3))
        jac = np.empty((N, m, 3, n))
        p2, d2, j2 = pts.reshape(N, -1), dirs.reshape(N, -1), jac.reshape(N, -1)
        F = None
        for s, e in self._chunks(N):
            F = self.features(q[s:e], F)
            f = F.T
            np.dot(f, mats["points"], out=p2[s:e])
            np.dot(f, mats["directions"], out=d2[s:e])
            np.dot(f, mats["jacobians"], out=j2[s:e])
        return pts, dirs, jac

    def contact_problem(
        self,
        q: np.ndarray,
        points: np.ndarray,
        directions: np.ndarray,
        g: np.ndarray | None = None,
        *,
        frames: bool = True,
    ) -> ContactProblem:
        """The contact map ``A = J_r^T`` (N, n, m) [m], without forming the (N, m, 3, n)
        contact Jacobians; with ``frames`` also the contact points and directions
        (N, m, 3) (else ``None``); with gravity ``g`` ((3,) or (N, 3) [m/s^2]) also
        ``S^T g_full`` (N, n) [N m] (else ``None``). Everything comes from one product
        of the features with a combined coefficient matrix per chunk.

        Raises:
            FingerError: ``g`` is given but gravity is not compiled (``gravity_ok``).
        """
        mats = self.contact_matrices(points, directions)
        N, m, n = len(q), self.m, self.n
        nm = n * m
        grav = Gravity(self, g, N, CHUNK) if g is not None else None
        M = self._combined_matrix(mats, frames, grav)
        A = np.empty((N, n, m))
        A2 = A.reshape(N, nm)
        pts = np.empty((N, m, 3)) if frames else None
        dirs = np.empty((N, m, 3)) if frames else None
        buf = np.empty((min(N, CHUNK), M.shape[1]))
        tmp = np.empty((min(N, CHUNK), nm))
        F = None
        for s, e in self._chunks(N):
            c = e - s
            F = self.features(q[s:e], F)
            b = buf[:c]
            np.dot(F.T, M, out=b)
            np.multiply(b[:, :nm], b[:, 2 * nm : 3 * nm], out=A2[s:e])
            np.multiply(b[:, nm : 2 * nm], b[:, 3 * nm : 4 * nm], out=tmp[:c])
            A2[s:e] += tmp[:c]
            col = 4 * nm
            if pts is not None and dirs is not None:  # frames
                pts[s:e] = b[:, col : col + 3 * m].reshape(c, m, 3)
                dirs[s:e] = b[:, col + 3 * m : col + 6 * m].reshape(c, m, 3)
                col += 6 * m
            if grav is not None:
                grav.take(b[:, col:], s, e)
        return ContactProblem(A, pts, dirs, grav.out if grav is not None else None)

    def _combined_matrix(self, mats: dict, frames: bool, grav: Gravity | None) -> np.ndarray:
        """The contact map blocks, then the frames and gravity asked for, side by side
        (cached per contact matrices, ``frames`` and gravity vector)."""
        key = (id(mats), frames, None if grav is None else (grav.g.ndim, grav.key))
        M = self._combined.get(key)
        if M is None:
            blocks = [mats["A"]]
            if frames:
                blocks += [mats["points"], mats["directions"]]
            if grav is not None:
                blocks.append(grav.M)
            M = np.ascontiguousarray(np.concatenate(blocks, axis=1))
            if len(self._combined) > 16:
                self._combined.clear()
            self._combined[key] = M
        return M

    # ------------------------------------------------------------------ gravity
    def gravity(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``S^T g_full`` (N, n) [N m] for gravity ``g`` (3,) or (N, 3) [m/s^2].

        Raises:
            FingerError: Gravity is not compiled (``gravity_ok`` is false).
        """
        N = len(q)
        grav = Gravity(self, g, N, CHUNK)
        F = None
        for s, e in self._chunks(N):
            F = self.features(q[s:e], F)
            grav.chunk(F.T, s, e)
        return grav.out

    @property
    def gravity_matrix(self) -> np.ndarray:
        """(K, 3, n): ``S^T g_full = sum_c g_c (F @ G[:, c, :])``.

        Raises:
            FingerError: Gravity is not compiled (``gravity_ok`` is false).
        """
        if self._G is None:
            raise FingerError(
                f"gravity is not compiled for this chain ({self.gravity_reason}); "
                "evaluate it with the Pinocchio backend"
            )
        return self._G


# ---------------------------------------------------------------------- compile
def compile_chain(
    model,
    S: np.ndarray,
    c: np.ndarray,
    axis: np.ndarray,
    joint_ids,
    link_translations,
    link_rotations,
    axis_tol: float = AXIS_TOL,
) -> PlanarChain:
    """Compile the planar kinematics of a Pinocchio model under a coupling, unchecked.

    The arguments are those of :func:`handmodel.model.backends._compile.chain_terms`
    (frames, units and shapes there); ``axis_tol`` is raised to at least
    :data:`AXIS_TOL`.

    Raises:
        NotCompilable: The phalanx frames cannot be compiled (the message says why).
    """
    tol = max(float(axis_tol), AXIS_TOL)
    chain = PlanarChain(
        chain_terms(model, S, c, axis, joint_ids, link_translations, link_rotations, tol)
    )
    chain.axis_tolerance = tol
    return chain


def admitted_error(chain: PlanarChain, S: np.ndarray, scale: float, reach: float = 1.0) -> float:
    """The compile check's bound on origins and Jacobians at postures within +-1 rad.

    ``CHECK_TOL * scale`` (round-off) plus ``2 * delta * travel * reach``: ``delta`` the
    chain's axis tolerance, ``travel`` the largest total joint rotation [rad] the
    coordinates produce within +-1 rad (the sum over joints of their row's 1-norm of
    ``S``), ``reach`` the largest distance of a frame from the base [m] (1 for the
    rotations, which are dimensionless), ``scale`` that reach, at least 1. A joint
    turned about ``z`` instead of its own axis ``delta`` away moves a point at distance
    ``r`` by at most ``delta |angle| r``, its Jacobian columns by as much per radian;
    the factor 2 covers the flexion axis's own rounding.
    """
    travel = float(np.abs(np.asarray(S, float)).sum())
    return CHECK_TOL * scale + 2.0 * chain.axis_tolerance * travel * reach


def compile_planar(
    reference: PinocchioBackend, axis: np.ndarray, axis_tol: float = AXIS_TOL
) -> tuple[PlanarChain | None, str]:
    """Compile the chain a Pinocchio backend evaluates, and check it against it.

    Args:
        reference: The backend to compile (its model, coupling and phalanx frames) and
            to check against.
        axis: (3,) flexion axis in the base frame.
        axis_tol: How far [rad] a moving joint's axis may be from ``axis`` and still be
            compiled (a file's rounding); the check then admits :func:`admitted_error`.

    Returns:
        The compiled chain (``None`` if it cannot be compiled or disagrees with the
        reference) and the reason it is ``None`` (empty otherwise). A chain whose
        gravity alone disagrees is returned with ``gravity_ok`` false.
    """
    try:
        chain = compile_chain(
            reference.model,
            reference.S,
            reference.c,
            axis,
            reference.joint_ids,
            reference.link_translations,
            reference.link_rotations,
            min(float(axis_tol), AXIS_TOL_CEILING),
        )
        return _checked(chain, reference), ""
    except NotCompilable as e:
        return None, str(e)
    except (ValueError, IndexError, TypeError, RuntimeError, np.linalg.LinAlgError) as e:
        # a model shape this compiler does not foresee: the Pinocchio loop still works
        return None, f"the planar compiler could not read the model ({e!r})"


def _checked(chain: PlanarChain, reference: PinocchioBackend) -> PlanarChain:
    """Compare with the reference at a few postures spread over +-1 rad.

    Returns:
        The chain, or the chain without gravity when only its gravity disagrees.

    Raises:
        NotCompilable: The compiled kinematics disagree.
    """
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (3, reference.n))
    q[0] = 0.0
    reach = float(np.abs(chain._M_origin).max()) * np.sqrt(3.0)
    scale = max(1.0, reach)
    admitted = admitted_error(chain, reference.S, scale, reach)
    unit = admitted_error(chain, reference.S, scale)
    chain.admitted = admitted
    got = chain.kinematics(q)
    ref = reference.kinematics(q)
    for a, b, what in zip(got, ref, ("origins", "rotations", "jacobians")):
        err = float(np.abs(a - b).max())
        chain.check_error[what] = err
        # rotations and the Jacobians' angular rows are dimensionless: no reach factor
        bound = admitted if what == "origins" else max(admitted, unit)
        if not err <= bound:
            raise NotCompilable(f"the compiled {what} differ from Pinocchio's by {err:.3g}")
    if not chain.gravity_ok:
        return chain
    g = np.array([0.3, -2.0, -9.81])
    err = float(np.abs(chain.gravity(q, g) - reference.gravity(q, g)).max())
    chain.check_error["gravity"] = err
    mass = float(sum(i.mass for i in reference.model.inertias))
    if not err <= admitted * max(mass, 1e-12) * 10.0:
        return chain.without_gravity(f"the compiled gravity differs from Pinocchio's by {err:.3g}")
    return chain
