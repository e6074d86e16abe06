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
:class:`~handmodel.Finger` then uses its per-sample Pinocchio loop. Every compiled model
is checked against Pinocchio at a few postures before it is used.
"""

from __future__ import annotations

import numpy as np

#: Samples evaluated per matrix product: bounds the working memory (about
#: ``CHUNK * (1 + 2 L)`` floats for the features plus one chunk of each output).
CHUNK = 4096

#: How far from parallel to the flexion axis a moving joint axis may be (sine of the
#: angle) for the chain to be compiled; looser axes fall back to Pinocchio.
AXIS_TOL = 1e-12

#: Agreement with Pinocchio required at compile time (absolute, in m, rad and N m per
#: unit of the model's scale).
CHECK_TOL = 1e-9


#: Up to this many samples the features are one cosine and sine per level; above, the
#: cosines and sines of the increments composed by angle addition (fewer trigonometric
#: evaluations per sample, more calls).
_DIRECT = 16


class NotCompilable(Exception):
    """The model is not a planar chain this module can evaluate (internal)."""


def _cross_matrix(z: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -z[2], z[1]], [z[2], 0.0, -z[0]], [-z[1], z[0], 0.0]])


def _plane_basis(z: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis ``e1, e2`` of the plane normal to ``z``, ``e1 x e2 = z``."""
    k = int(np.argmin(np.abs(z)))
    a = np.zeros(3)
    a[k] = 1.0
    e1 = a - (a @ z) * z
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    return np.column_stack([e1, e2])


class PlanarChain:
    """A planar kinematic tree as coefficient matrices over trigonometric features.

    Built by :func:`compile_chain`; all arrays are in the base frame, SI units.

    Attributes:
        n: Number of independent coordinates.
        m: Number of phalanges (link frames of interest).
        levels: (L, n) rows ``Phi``: the distinct non-zero rotation angles of the bodies
            about ``z`` as linear functions of ``q`` [rad/rad].
        parents: Per level, the level of the body it turns from (0: the base).
        increments: (I, n) the distinct rows ``Phi_level - Phi_parent``; the features
            are built from their cosines and sines by angle addition.
        axis: (3,) unit flexion axis ``z``.
        kinematics_ok: The phalanx frames are compiled.
        gravity_ok: Every body whose weight depends on ``q`` is compiled.
        gravity_reason: Why not, when ``gravity_ok`` is false.
    """

    def __init__(self, levels, parents, axis, plane, links, gravity, kinematics_ok, gravity_ok):
        self.levels = np.ascontiguousarray(levels, dtype=float)
        self.n = self.levels.shape[1]
        self.L = self.levels.shape[0]
        self.K = 1 + 2 * self.L
        # Each level is its parent level turned by an increment Phi_l - Phi_parent: the
        # features are built by angle addition from the cosines and sines of the
        # distinct increments (for a SoftHand finger, of the three coordinates).
        self.parents = [int(p) for p in parents]
        incs: list[tuple] = []
        self._steps = []
        for lvl in range(1, self.L + 1):
            p = self.parents[lvl - 1]
            row = self.levels[lvl - 1] - (self.levels[p - 1] if p else 0.0)
            key = tuple(row)
            if key not in incs:
                incs.append(key)
            self._steps.append((lvl, p, incs.index(key)))
        self.increments = np.array(incs, float).reshape(len(incs), self.n)
        self._inc = np.ascontiguousarray(self.increments)
        self.axis = axis
        self.plane = plane  # (3, 2)
        self.kinematics_ok = kinematics_ok
        self.gravity_ok = gravity_ok
        # links: list of dicts with 'pos' (K,3), 'jac' (K,3,n), 'rot' (K,3,3), 'level',
        # 'R0' (3,3), 'phi' (n,) for each phalanx link frame
        self._links = links
        self.m = len(links)
        if kinematics_ok:
            m, n, K = self.m, self.n, self.K
            self._M_origin = np.ascontiguousarray(
                np.stack([lk["pos"] for lk in links], axis=1).reshape(K, m * 3)
            )
            self._M_rot = np.ascontiguousarray(
                np.stack([lk["rot"] for lk in links], axis=1).reshape(K, m * 9)
            )
            jac = np.zeros((K, m, 6, n))
            for k, lk in enumerate(links):
                jac[:, k, :3, :] = lk["jac"]
                jac[0, k, 3:, :] = np.outer(axis, lk["phi"])
            self._M_jac = np.ascontiguousarray(jac.reshape(K, m * 6 * n))
        self._G = gravity  # (K, 3, n): g_reduced = einsum("kcn,c", G, g) . F
        self._contact_cache: tuple | None = None
        self._combined: dict = {}  # combined coefficient matrices of contact_problem
        self._gravity_maps: dict = {}  # gravity maps folded with one g vector
        self.gravity_reason = ""

    # ------------------------------------------------------------------ features
    def features(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(K, C) features ``[1, cos(Phi q), sin(Phi q)]`` of a (C, n) chunk, feature-major
        (use its transpose as the (C, K) left factor of the coefficient matrices)."""
        C, L = len(q), self.L
        if out is None or out.shape[1] != C:
            out = np.empty((self.K, C))
        out[0] = 1.0
        if not L:
            return out
        if C <= _DIRECT:  # few samples: fewer calls with one cosine per level
            phi = self.levels @ q.T  # (L, C)
            np.cos(phi, out=out[1 : 1 + L])
            np.sin(phi, out=out[1 + L :])
            return out
        inc = self._inc @ q.T  # (I, C)
        ci, si = np.cos(inc), np.sin(inc)
        tmp = np.empty(C)
        for lvl, p, k in self._steps:
            c, s = out[lvl], out[L + lvl]
            if p == 0:
                c[:] = ci[k]
                s[:] = si[k]
                continue
            cp, sp = out[p], out[L + p]
            np.multiply(cp, ci[k], out=c)
            np.multiply(sp, si[k], out=tmp)
            c -= tmp
            np.multiply(sp, ci[k], out=s)
            np.multiply(cp, si[k], out=tmp)
            s += tmp
        return out

    def _chunks(self, N: int):
        for s in range(0, N, CHUNK):
            yield s, min(N, s + CHUNK)

    # ------------------------------------------------------------------ link frames
    def kinematics(self, q: np.ndarray):
        """Origins (N, m, 3), rotations (N, m, 3, 3), jacobians (N, m, 6, n) of the
        phalanx link frames for validated coordinates ``q`` (N, n); see
        :meth:`Finger.kinematics`."""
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
            pos, jac = self._term(lk["level"], lk["R0"] @ r, lk["phi"])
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

    def _term(self, level: int, v: np.ndarray, phi: np.ndarray):
        """Coefficients of ``Rot(z, phi_level) v`` and of its Jacobian, (K, 3), (K, 3, n)."""
        K, L, z = self.K, self.L, self.axis
        pos = np.zeros((K, 3))
        jac = np.zeros((K, 3, self.n))
        if level == 0:
            pos[0] = v
            return pos, jac
        vz = (v @ z) * z
        vp = v - vz
        vc = np.cross(z, v)
        pos[0] = vz
        pos[level] = vp
        pos[L + level] = vc
        jac[level] = np.outer(vc, phi)
        jac[L + level] = np.outer(-vp, phi)
        return pos, jac

    def contact_frames(self, q, points, directions):
        """Contact points (N, m, 3), directions (N, m, 3) and Jacobians (N, m, 3, n)."""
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

    def contact_problem(self, q, points, directions, *, frames: bool = True, g=None):
        """The contact map ``A = J_r^T`` (N, n, m) [m], without forming the (N, m, 3, n)
        contact Jacobians; with ``frames`` also the contact points and directions
        (N, m, 3) (else ``None``); with gravity ``g`` ((3,) or (N, 3) [m/s^2]) also
        ``S^T g_full`` (N, n) [N m] (else ``None``). Everything comes from one product
        of the features with a combined coefficient matrix per chunk.

        Returns:
            A, points, directions, gravity.
        """
        mats = self.contact_matrices(points, directions)
        N, m, n = len(q), self.m, self.n
        nm = n * m
        grav = _Gravity(self, g, N) if g is not None else None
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
            if frames:
                pts[s:e] = b[:, col : col + 3 * m].reshape(c, m, 3)
                dirs[s:e] = b[:, col + 3 * m : col + 6 * m].reshape(c, m, 3)
                col += 6 * m
            if grav is not None:
                grav.take(b[:, col:], s, e)
        return A, pts, dirs, (grav.out if grav is not None else None)

    # ------------------------------------------------------------------ gravity
    def gravity(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``S^T g_full`` (N, n) [N m] for gravity ``g`` (3,) or (N, 3) [m/s^2]."""
        N = len(q)
        grav = _Gravity(self, g, N)
        F = None
        for s, e in self._chunks(N):
            F = self.features(q[s:e], F)
            grav.chunk(F.T, s, e)
        return grav.out

    @property
    def gravity_matrix(self) -> np.ndarray:
        """(K, 3, n): ``S^T g_full = sum_c g_c (F @ G[:, c, :])``."""
        return self._G


class _Gravity:
    """Accumulates ``S^T g_full`` chunk by chunk (g one vector, or one per sample)."""

    def __init__(self, chain: PlanarChain, g: np.ndarray, N: int) -> None:
        if chain._G is None:
            raise NotCompilable("gravity is not compiled for this chain")
        K, n = chain.K, chain.n
        self.g = np.asarray(g, float)
        self.out = np.empty((N, n))
        self.key = self.g.tobytes() if self.g.ndim == 1 else b""
        if self.g.ndim == 1:
            M = chain._gravity_maps.get(self.key)
            if M is None:  # one gravity vector: folded into the map, kept for reuse
                M = np.ascontiguousarray(np.einsum("kcn,c->kn", chain._G, self.g))
                if len(chain._gravity_maps) > 16:
                    chain._gravity_maps.clear()
                chain._gravity_maps[self.key] = M
            self.M = M
        else:
            self.M = np.ascontiguousarray(chain._G.reshape(K, 3 * n))
            self.H = np.empty((min(N, CHUNK), 3, n))

    def chunk(self, f: np.ndarray, s: int, e: int) -> None:
        """Evaluate samples ``s:e`` from their (C, K) features."""
        if self.g.ndim == 1:
            np.dot(f, self.M, out=self.out[s:e])
            return
        c = e - s
        H = self.H[:c]
        np.dot(f, self.M, out=H.reshape(c, -1))
        np.einsum("nc,nci->ni", self.g[s:e], H, out=self.out[s:e])

    def take(self, cols: np.ndarray, s: int, e: int) -> None:
        """Samples ``s:e`` from their product with :attr:`M`, (C, n) or (C, 3 n)."""
        if self.g.ndim == 1:
            self.out[s:e] = cols
        else:
            c = e - s
            np.einsum("nc,nci->ni", self.g[s:e], cols.reshape(c, 3, -1), out=self.out[s:e])


def compile_chain(
    model,
    S: np.ndarray,
    c: np.ndarray,
    axis: np.ndarray,
    joint_ids,
    link_placements,
) -> PlanarChain:
    """Compile the planar kinematics of a Pinocchio model under a coupling.

    Args:
        model: Pinocchio model (every joint one revolute coordinate).
        S: (nq, n) coupling matrix, rows in the model's configuration order.
        c: (nq,) coupling offsets [rad].
        axis: (3,) flexion axis in the base frame.
        joint_ids: Parent joint id of each phalanx link frame.
        link_placements: Pinocchio ``SE3`` of each phalanx link frame in its joint frame.

    Raises:
        NotCompilable: The phalanx frames cannot be compiled (the message says why).
    """
    import pinocchio as pin

    S = np.asarray(S, float)
    c = np.asarray(c, float)
    n = S.shape[1]
    z = np.asarray(axis, float)
    z = z / np.linalg.norm(z)
    nj = model.njoints
    data = model.createData()
    pin.computeJointJacobians(model, data, c)

    ok = np.ones(nj, bool)  # body j's placement is compilable
    why = [""] * nj
    phi = np.zeros((nj, n))
    for j in range(1, nj):
        p = model.parents[j]
        joint = model.joints[j]
        name = model.names[j]
        ok[j] = ok[p]
        why[j] = why[p]
        if joint.nq != 1 or joint.nv != 1:
            ok[j], why[j] = False, f"joint {name!r} is not a one-coordinate joint"
            continue
        row = S[joint.idx_q]
        if not np.any(row != 0):
            phi[j] = phi[p]
            continue
        sub = np.asarray(pin.getJointJacobian(model, data, j, pin.LOCAL)).reshape(6, -1)
        sub = sub[:, joint.idx_v]
        lin, ang = sub[:3], sub[3:]
        if np.linalg.norm(lin) > AXIS_TOL or abs(np.linalg.norm(ang) - 1.0) > 1e-9:
            ok[j], why[j] = False, f"joint {name!r} is not a revolute joint about its origin"
            continue
        w = data.oMi[j].rotation @ ang
        if np.linalg.norm(np.cross(w, z)) > AXIS_TOL:
            ok[j] = False
            why[j] = (
                f"joint {name!r} moves with the coordinates and its axis "
                f"{np.round(w, 9).tolist()} is not parallel to the flexion axis"
            )
            continue
        phi[j] = phi[p] + np.sign(w @ z) * row

    # distinct non-zero angle rows among the bodies that matter
    rows: list[tuple] = []
    parents: list[int] = []  # level of the parent body where each level first appears
    level = np.zeros(nj, int)
    for j in range(1, nj):
        key = tuple(phi[j])
        if not any(key):
            continue
        if key not in rows:
            rows.append(key)
            parents.append(int(level[model.parents[j]]))
        level[j] = rows.index(key) + 1
    levels = np.array(rows, float).reshape(len(rows), n)
    chain = PlanarChain(levels, parents, z, _plane_basis(z), [], None, False, False)

    # world position coefficients of every joint origin, parents first
    K = chain.K
    pos = np.zeros((nj, K, 3))
    jac = np.zeros((nj, K, 3, n))
    for j in range(1, nj):
        p = model.parents[j]
        d = data.oMi[j].translation - data.oMi[p].translation
        tp, tj = chain._term(level[p], d, phi[p])
        pos[j] = pos[p] + tp
        jac[j] = jac[p] + tj

    def rot(j: int, R: np.ndarray) -> np.ndarray:
        out = np.zeros((K, 3, 3))
        R0 = data.oMi[j].rotation @ R
        if level[j] == 0:
            out[0] = R0
            return out
        zz = np.outer(z, z) @ R0
        out[0] = zz
        out[level[j]] = R0 - zz
        out[chain.L + level[j]] = _cross_matrix(z) @ R0
        return out

    links = []
    for jid, M in zip(joint_ids, link_placements):
        jid = int(jid)
        if not ok[jid]:
            raise NotCompilable(why[jid])
        R0 = data.oMi[jid].rotation
        t_link = np.array(M.translation, float)
        R_link = np.array(M.rotation, float)
        tp, tj = chain._term(level[jid], R0 @ t_link, phi[jid])
        links.append(
            {
                "level": int(level[jid]),
                "phi": phi[jid].copy(),
                "R0": R0.copy(),
                "t_link": t_link,
                "R_link": R_link,
                "base_pos": pos[jid].copy(),
                "base_jac": jac[jid].copy(),
                "pos": pos[jid] + tp,
                "jac": jac[jid] + tj,
                "rot": rot(jid, R_link),
            }
        )

    # gravity: sum over every body whose weight does work on the coordinates
    G = np.zeros((K, 3, n))
    gravity_ok, gravity_reason = True, ""
    for j in range(1, nj):
        inertia = model.inertias[j]
        if inertia.mass == 0:
            continue
        moves = any(np.any(S[model.joints[i].idx_q] != 0) for i in _ancestors(model, j))
        if not moves:
            continue
        if not ok[j]:
            gravity_ok = False
            gravity_reason = f"body of joint {model.names[j]!r}: {why[j]}"
            break
        R0 = data.oMi[j].rotation
        _, tj = chain._term(level[j], R0 @ inertia.lever, phi[j])
        G -= inertia.mass * (jac[j] + tj)
    out = PlanarChain(
        levels, parents, z, chain.plane, links, G if gravity_ok else None, True, gravity_ok
    )
    out.gravity_reason = gravity_reason
    return out


def _ancestors(model, j: int):
    while j > 0:
        yield j
        j = model.parents[j]


def compile_finger(finger) -> tuple[PlanarChain | None, str]:
    """Compile a :class:`~handmodel.Finger`'s chain and check it against Pinocchio.

    Returns:
        The compiled chain (``None`` if it cannot be compiled or disagrees with
        Pinocchio) and the reason it is ``None`` (empty otherwise).
    """
    try:
        chain = compile_chain(
            finger.model,
            finger.S,
            finger.coupling.c,
            finger.flexion_axis,
            finger._jid,
            finger._link_in_joint,
        )
        return chain, _check(chain, finger)
    except NotCompilable as e:
        return None, str(e)
    except (ValueError, IndexError, TypeError, RuntimeError, np.linalg.LinAlgError) as e:
        # a model shape this compiler does not foresee: the Pinocchio loop still works
        return None, f"the planar compiler could not read the model ({e!r})"


def _check(chain: PlanarChain, finger) -> str:
    """Compare with Pinocchio at a few postures spread over +-1 rad.

    Raises:
        NotCompilable: The compiled kinematics disagree (the gravity term alone is
            switched off when only it disagrees).
    """
    q = np.random.default_rng(0).uniform(-1.0, 1.0, (3, finger.n))
    q[0] = 0.0
    scale = max(1.0, float(np.abs(chain._M_origin).max()))
    got = chain.kinematics(q)
    ref = finger._kinematics_pinocchio(q)
    for a, b, what in zip(got, ref, ("origins", "rotations", "jacobians")):
        err = float(np.abs(a - b).max())
        if not err <= CHECK_TOL * scale:
            raise NotCompilable(f"the compiled {what} differ from Pinocchio's by {err:.3g}")
    if chain.gravity_ok:
        g = np.array([0.3, -2.0, -9.81])
        err = float(np.abs(chain.gravity(q, g) - finger._gravity_pinocchio(q, g)).max())
        mass = float(sum(i.mass for i in finger.model.inertias))
        if not err <= CHECK_TOL * scale * max(mass, 1e-12) * 10.0:
            chain.gravity_ok = False
            chain._G = None
            chain.gravity_reason = f"the compiled gravity differs from Pinocchio's by {err:.3g}"
    return ""
