"""A planar under-actuated finger: phalanges, contacts, reduced Jacobian and gravity.

Frames and signs:

* The *base frame* is the frame of the URDF's root link (Pinocchio's world). Positions,
  directions and gravity are expressed in it unless a docstring says otherwise.
* ``q`` is the vector of independent coordinates [rad], the masters of the coupling
  (see :mod:`handmodel.model.coupling`); for a rolling (CORE) joint written as two revolute
  halves plus a ``<mimic>`` twin, it is the *half* angle, and its generalised force is
  the sum of the torques on both halves.
* Joint axes are taken as written in the URDF: a positive joint angle flexes the finger.
  The default contact normal of a phalanx is ``axis x u`` (``u`` the unit vector along
  the phalanx), the side the phalanx moves toward as its joint angle grows: its palmar
  side. Contact forces are the forces the phalanges exert on the object along that
  normal; the object's reaction on the finger is their opposite.
* ``reduced_jacobian(q)[i, j]`` is the generalised force on coordinate ``i`` produced by
  a unit force on phalanx ``j`` at its contact point along its contact direction,
  ``(J_full S)^T n``: the matrix ``J_r^T`` of the paper's eq. (22). Equilibrium with
  contact forces ``lambda >= 0`` reads ``J_r^T lambda = r f - E(q) - G(q)``.
* ``gravity(q, g)`` is the generalised force gravity exerts, with the sign Pinocchio
  uses (the torque the actuators must supply to hold the posture), ``S^T g_full``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .._validation import as_batch, as_vectors
from ..description import urdf as _urdf
from ..description.tree import PARALLEL_TOL, Phalanx, measure_phalanges, serial_chain
from ..exceptions import (
    ContactError,
    FingerError,
    ParameterError,
    PlanarityError,
    UnknownNameError,
)
from .backends import planar as _planar
from .contact import Contact
from .coupling import Coupling, CouplingSpec


def _skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


class Finger:
    """A planar serial finger with coupled joints, built on a Pinocchio model.

    Build one with :meth:`from_urdf`. The Pinocchio model has every URDF joint
    independent; the :class:`~handmodel.model.coupling.Coupling` maps the finger's ``n``
    independent coordinates to it, and joints outside the finger are locked.

    Attributes:
        robot: The loaded URDF and its full Pinocchio model.
        coupling: ``q_full = S q + c`` over every model joint.
        joints: The finger's movable joints, base to tip.
        phalanges: Link names of the phalanges, base to tip.
        contacts: One :class:`Contact` per phalanx, in the same order.
        base: The base frame's link (the URDF root).
        flexion_axis: (3,) unit flexion axis in the base frame.
    """

    def __init__(
        self,
        robot: _urdf.RobotDescription,
        coupling: Coupling,
        joints: Sequence[str],
        phalanges: Sequence[Phalanx],
        contacts: Sequence[Contact],
        name: str = "finger",
    ) -> None:
        import pinocchio as pin

        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.coupling = coupling
        self.name = name
        self.joints = tuple(joints)
        self.phalanx_info = tuple(phalanges)
        self.phalanges = tuple(p.link for p in phalanges)
        self.contacts = tuple(contacts)
        self.base = robot.root_link
        if [c.link for c in self.contacts] != list(self.phalanges):
            raise ContactError("contacts must be given one per phalanx, in phalanx order")

        # Per phalanx: parent joint id, link placement in the joint frame.
        self._jid = np.array([self.model.getJointId(p.joint) for p in phalanges])
        self._link_in_joint = []
        for p in phalanges:
            fid = self.model.getFrameId(p.link, pin.BODY)
            self._link_in_joint.append(self.model.frames[fid].placement.copy())
        self._t_link = np.array([M.translation for M in self._link_in_joint])
        self._R_link = np.array([M.rotation for M in self._link_in_joint])
        # Contact points and directions in their link frames.
        self._c_point = np.array([c.point for c in self.contacts])
        self._c_dir = np.array([c.direction for c in self.contacts])

        ids = [self.model.getJointId(j) for j in self.joints]
        self._vidx = np.array([self.model.joints[i].idx_v for i in ids])
        infos = [robot.joint(j) for j in self.joints]
        # chain joint angles as an affine map of q, and their URDF limits [rad]
        self._chain_limits = (
            np.ascontiguousarray(self.S[self._vidx].T),
            self.coupling.c[self._vidx],
            np.array([i.lower for i in infos]),
            np.array([i.upper for i in infos]),
        )
        q0 = self.coupling.full(np.zeros(self.n))
        pin.forwardKinematics(self.model, self.data, q0)
        axes = []
        for j, i in zip(self.joints, ids):
            info = robot.joint(j)
            axes.append(self.data.oMi[i].rotation @ info.axis)
        self.flexion_axis = axes[0] / np.linalg.norm(axes[0])
        self._axis_sign = np.sign(np.array(axes) @ self.flexion_axis)

        self.lower, self.upper = self._coordinate_limits()
        # Vectorised planar kinematics compiled from the model (None: Pinocchio loop).
        self._planar, self._planar_reason = _planar.compile_finger(self)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        contacts: Mapping[str, object] | None = None,
        *,
        coupling: Coupling | CouplingSpec | None = None,
        use_mimic: bool = True,
        ignore_mimic: Iterable[str] = (),
        locked: Mapping[str, float] | None = None,
        phalanges: Sequence[str] | None = None,
        tip: str | Sequence[float] | None = None,
        package_dirs: Sequence[str] | None = None,
    ) -> Finger:
        """Load a planar under-actuated finger from a URDF file.

        Args:
            path: The ``.urdf`` file.
            contacts: ``{link: (point_xyz, direction_xyz)}`` in the link frame [m], for
                the phalanges whose contact is not the default (midpoint, palmar normal).
            coupling: A :class:`Coupling`, or ``{joint: (master, multiplier, offset)}``
                added to (and overriding) the URDF's ``<mimic>`` tags.
            use_mimic: Read the URDF's ``<mimic>`` tags as rigid couplings.
            ignore_mimic: Joints whose ``<mimic>`` is not a constraint.
            locked: ``{joint: angle}`` [rad] for model joints held fixed.
            phalanges: The phalanx links, base to tip; default: every child link of a
                finger joint that has geometry (massless, geometry-free links are the
                virtual links of rolling joints).
            tip: The distal phalanx's far end: a link fixed to it, or a point in its frame
                [m]. Default: a link fixed to the distal phalanx if there is exactly one,
                else the farthest extent of its geometry along the finger.
            package_dirs: Folders for ``package://`` paths (meshes).

        Raises:
            URDFError: The file cannot be read or is not a valid URDF.
            CouplingError: A coupling is inconsistent.
            FingerError: The chain branches, has no joint, or a phalanx has zero length.
            PlanarityError: The flexion axes are not parallel.
            ContactError: A contact names an unknown link or is malformed.
        """
        robot = _urdf.load(path, package_dirs)
        return cls.from_description(
            robot,
            contacts,
            coupling=coupling,
            use_mimic=use_mimic,
            ignore_mimic=ignore_mimic,
            locked=locked,
            phalanges=phalanges,
            tip=tip,
        )

    @classmethod
    def from_description(
        cls,
        robot: _urdf.RobotDescription,
        contacts: Mapping[str, object] | None = None,
        *,
        coupling: Coupling | CouplingSpec | None = None,
        use_mimic: bool = True,
        ignore_mimic: Iterable[str] = (),
        locked: Mapping[str, float] | None = None,
        phalanges: Sequence[str] | None = None,
        tip: str | Sequence[float] | None = None,
        chain: Sequence[str] | None = None,
        name: str = "finger",
    ) -> Finger:
        """Build a finger from an already loaded URDF (see :meth:`from_urdf`).

        Args:
            chain: The finger's movable joints, base to tip; default: the model's only
                serial chain of movable joints.
            name: A label for messages and viewers.
        """
        joints = list(chain) if chain is not None else serial_chain(robot)
        if not joints:
            raise FingerError(
                "the model has no revolute joint; a finger needs at least one flexion joint"
            )
        full = coupling_for(
            robot,
            joints,
            coupling=coupling,
            use_mimic=use_mimic,
            ignore_mimic=ignore_mimic,
            locked=locked,
        )
        _check_planar(robot, full, joints)
        infos = measure_phalanges(robot, joints, phalanges, tip)
        given = dict(contacts or {})
        names = [p.link for p in infos]
        for link in given:
            if link not in names:
                hint = (
                    "it is not a phalanx of this finger"
                    if link in robot.urdf.link_map
                    else "no such link in the URDF"
                )
                raise ContactError(
                    f"contact on unknown link {link!r} ({hint}); phalanges: {', '.join(names)}",
                    link=link,
                )
        cts = [
            Contact.coerce(p.link, given[p.link])
            if p.link in given
            else Contact(p.link, p.midpoint, p.normal)
            for p in infos
        ]
        return cls(robot, full, joints, infos, cts, name=name)

    # ------------------------------------------------------------------ sizes, names
    @property
    def n(self) -> int:
        """Number of independent coordinates."""
        return self.coupling.n

    @property
    def m(self) -> int:
        """Number of phalanges (contacts)."""
        return len(self.phalanges)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names of the independent coordinates (their master joints)."""
        return self.coupling.coordinate_names

    @property
    def S(self) -> np.ndarray:
        """(n_full, n) coupling matrix, ``d q_full / d q``."""
        return self.coupling.S

    def __repr__(self) -> str:
        return (
            f"Finger({self.name!r}, n={self.n}, phalanges={list(self.phalanges)}, "
            f"coordinates={list(self.coordinate_names)})"
        )

    # ------------------------------------------------------------------ coordinates
    def full_configuration(self, q) -> np.ndarray:
        """Model joint vector(s) ``S q + c`` [rad], in Pinocchio's order."""
        return self.coupling.full(q)

    def _relative_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Relative phalanx angles as an affine function of q: ``theta = A q + b``."""
        rows = np.zeros((self.m, self.coupling.n_full))
        col = {j: k for k, j in enumerate(self.joints)}
        vidx = {j: int(v) for j, v in zip(self.joints, self._vidx)}
        prev = 0
        for k, p in enumerate(self.phalanx_info):
            stop = col[p.joint] + 1
            for j in self.joints[prev:stop]:
                rows[k, vidx[j]] = self._axis_sign[col[j]]
            prev = stop
        return rows @ self.S, rows @ self.coupling.c

    def relative_angles(self, q) -> np.ndarray:
        """Angle of each phalanx relative to the previous one (the first: to the base).

        The sum of the signed joint angles between them [rad], zero in the URDF's zero
        posture; this is what a pair of IMUs or an encoder per joint measures.

        Returns:
            (m,) or (N, m) angles [rad].
        """
        arr, single = as_batch(q, self.n, "q")
        A, b = self._relative_matrix()
        out = arr @ A.T + b
        return out[0] if single else out

    def from_relative_angles(self, theta) -> np.ndarray:
        """Independent coordinates from relative phalanx angles (inverse of
        :meth:`relative_angles`, least squares where there are more phalanges than
        coordinates).

        Raises:
            FingerError: The relative angles do not determine the coordinates.
        """
        arr, single = as_batch(theta, self.m, "theta")
        A, b = self._relative_matrix()
        if np.linalg.matrix_rank(A) < self.n:
            raise FingerError("the relative phalanx angles do not determine the coordinates")
        q, *_ = np.linalg.lstsq(A, (arr - b).T, rcond=None)
        return q.T[0] if single else q.T

    def _coordinate_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lower = np.full(self.n, -np.inf)
        upper = np.full(self.n, np.inf)
        for j, v in zip(self.joints, self._vidx):
            info = self.robot.joint(j)
            row = self.S[v]
            nz = np.flatnonzero(np.abs(row) > 1e-15)
            if len(nz) != 1:
                continue
            k = nz[0]
            a, b = row[k], self.coupling.c[v]
            lo, hi = (info.lower - b) / a, (info.upper - b) / a
            if a < 0:
                lo, hi = hi, lo
            lower[k] = max(lower[k], lo)
            upper[k] = min(upper[k], hi)
        return lower, upper

    def within_limits(self, q, tol: float = 1e-9) -> np.ndarray:
        """Whether every finger joint is within its URDF limits (``tol`` [rad] slack).

        Returns:
            bool, or (N,) bools.
        """
        arr, single = as_batch(q, self.n, "q")
        St, c, lower, upper = self._chain_limits
        chain = arr @ St
        chain += c
        ok = np.all((chain >= lower - tol) & (chain <= upper + tol), axis=1)
        return bool(ok[0]) if single else ok

    # ------------------------------------------------------------------ kinematics
    def _backend(self, backend: str, gravity: bool = False) -> bool:
        """Whether to use the compiled planar evaluation (see :meth:`kinematics`)."""
        chain = getattr(self, "_planar", None)
        usable = chain is not None and (chain.gravity_ok if gravity else chain.kinematics_ok)
        if backend == "auto":
            return usable
        if backend == "pinocchio":
            return False
        if backend == "planar":
            if not usable:
                reason = getattr(self, "_planar_reason", "") or (
                    chain.gravity_reason if chain is not None else "it is not a planar chain"
                )
                raise FingerError(
                    f"finger {self.name!r} has no compiled planar model ({reason}); "
                    "use backend='auto' or 'pinocchio'"
                )
            return True
        raise ParameterError(
            f"unknown backend {backend!r}; choose 'auto', 'planar' or 'pinocchio'"
        )

    def kinematics(self, q, *, backend: str = "auto") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Placement and reduced Jacobian of every phalanx link frame.

        Args:
            q: (n,) or (N, n) coordinates [rad].
            backend: ``"auto"`` (default): the vectorised planar evaluation compiled
                from the Pinocchio model at construction, or the per-sample Pinocchio
                loop where the model could not be compiled; ``"planar"`` or
                ``"pinocchio"`` to force one (the results agree to round-off).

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
        if self._backend(backend):
            return self._planar.kinematics(arr)
        return self._kinematics_pinocchio(arr)

    def _kinematics_pinocchio(self, arr: np.ndarray):
        """:meth:`kinematics` by Pinocchio, one sample at a time (validated (N, n) q)."""
        import pinocchio as pin

        full = arr @ self.S.T + self.coupling.c
        N, m = len(arr), self.m
        origins = np.empty((N, m, 3))
        rotations = np.empty((N, m, 3, 3))
        jac = np.empty((N, m, 6, self.n))
        model, data, S = self.model, self.data, self.S
        for s in range(N):
            pin.computeJointJacobians(model, data, full[s])
            for k, jid in enumerate(self._jid):
                M = data.oMi[int(jid)]
                J6 = pin.getJointJacobian(model, data, int(jid), pin.LOCAL_WORLD_ALIGNED)
                J6 = np.asarray(J6).reshape(6, -1) @ S  # (6,) when the model has one joint
                r = M.rotation @ self._t_link[k]
                origins[s, k] = M.translation + r
                rotations[s, k] = M.rotation @ self._R_link[k]
                jac[s, k, :3] = J6[:3] - _skew(r) @ J6[3:]
                jac[s, k, 3:] = J6[3:]
        return origins, rotations, jac

    def point_jacobian(self, q, phalanx: int | str, point) -> tuple[np.ndarray, np.ndarray]:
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
        J = jac[:, k, :3] - _skew(r) @ jac[:, k, 3:]
        return origins[:, k] + r, J

    def phalanx_index(self, phalanx: int | str) -> int:
        """Index of a phalanx given by index or link name."""
        if isinstance(phalanx, str):
            try:
                return self.phalanges.index(phalanx)
            except ValueError:
                raise UnknownNameError("phalanx", phalanx, self.phalanges) from None
        if not 0 <= int(phalanx) < self.m:
            raise UnknownNameError("phalanx", str(phalanx), map(str, range(self.m)))
        return int(phalanx)

    def contact_frames(
        self, q, *, backend: str = "auto"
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
        if self._backend(backend):
            return self._planar.contact_frames(arr, self._c_point, self._c_dir)
        origins, rotations, jac = self._kinematics_pinocchio(arr)
        r = np.einsum("nkij,kj->nki", rotations, self._c_point)
        dirs = np.einsum("nkij,kj->nki", rotations, self._c_dir)
        J = jac[:, :, :3] - _skew(r) @ jac[:, :, 3:]
        return origins + r, dirs, J

    def contact_points(self, q) -> np.ndarray:
        """(m, 3) or (N, m, 3) contact points in the base frame [m]."""
        _, single = as_batch(q, self.n, "q")
        p, _, _ = self.contact_frames(q)
        return p[0] if single else p

    def contact_directions(self, q) -> np.ndarray:
        """(m, 3) or (N, m, 3) unit contact directions in the base frame."""
        _, single = as_batch(q, self.n, "q")
        _, d, _ = self.contact_frames(q)
        return d[0] if single else d

    def reduced_jacobian(self, q, *, backend: str = "auto") -> np.ndarray:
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
        if self._backend(backend):
            A, _, _, _ = self._planar.contact_problem(
                arr, self._c_point, self._c_dir, frames=False
            )
        else:
            _, d, J = self.contact_frames(arr, backend="pinocchio")
            A = np.einsum("nkc,nkci->nik", d, J)
        return A[0] if single else A

    def gravity(self, q, g=(0.0, 0.0, -9.81), *, backend: str = "auto") -> np.ndarray:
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
        if np.ndim(g) == 1:
            gs, _ = as_batch(g, 3, "g")
            gs = gs[0]
        else:
            gs = as_vectors(g, len(arr), "g")
        if self._backend(backend, gravity=True):
            out = self._planar.gravity(arr, gs)
        else:
            out = self._gravity_pinocchio(arr, gs)
        return out[0] if single else out

    def _gravity_pinocchio(self, arr: np.ndarray, g: np.ndarray) -> np.ndarray:
        """:meth:`gravity` by Pinocchio, one sample at a time (validated (N, n) q)."""
        import pinocchio as pin

        gs = as_vectors(g, len(arr), "g")
        full = arr @ self.S.T + self.coupling.c
        out = np.empty((len(arr), self.n))
        model, data = self.model, self.data
        saved = model.gravity.linear.copy()
        try:
            for s in range(len(arr)):
                model.gravity.linear = gs[s]
                out[s] = self.S.T @ pin.computeGeneralizedGravity(model, data, full[s])
        finally:
            model.gravity.linear = saved
        return out

    @property
    def masses(self) -> np.ndarray:
        """(m,) mass of each phalanx body [kg] (Pinocchio's, fixed children merged)."""
        return np.array([self.model.inertias[int(j)].mass for j in self._jid])


# ---------------------------------------------------------------------- helpers
def coupling_for(
    robot: _urdf.RobotDescription,
    joints: Sequence[str],
    *,
    coupling: Coupling | CouplingSpec | None = None,
    use_mimic: bool = True,
    ignore_mimic: Iterable[str] = (),
    locked: Mapping[str, float] | None = None,
) -> Coupling:
    """The coupling of a chain of joints over the whole model: coordinates are the roots
    of the chain's joints; every other model joint is locked (default angle 0)."""
    names = robot.movable_joints
    if isinstance(coupling, Coupling):
        if coupling.joint_names != names:
            raise FingerError(
                "the Coupling's joint_names must be the model's movable joints in order: "
                + ", ".join(names)
            )
        full = coupling
    else:
        base = robot.mimics if use_mimic else {}
        full = Coupling.from_spec(
            names, coupling or {}, base=base, ignore=ignore_mimic, locked=locked
        )
    # keep only the coordinates that move the chain
    idx = [names.index(j) for j in joints]
    used = [
        name for k, name in enumerate(full.coordinate_names) if np.any(np.abs(full.S[idx, k]) > 0)
    ]
    locked_values = dict(locked or {})
    return full.select(used, {k: locked_values.get(k, 0.0) for k in full.coordinate_names})


def _check_planar(robot: _urdf.RobotDescription, coupling: Coupling, joints: Sequence[str]):
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, coupling.c)
    ref = None
    for j in joints:
        jid = model.getJointId(j)
        axis = data.oMi[jid].rotation @ robot.joint(j).axis
        if ref is None:
            ref, first = axis, j
            continue
        if np.linalg.norm(np.cross(ref, axis)) > PARALLEL_TOL:
            raise PlanarityError(
                f"joint {j!r} flexes about {np.round(axis, 6).tolist()} in the base frame, "
                f"not parallel to {first!r} ({np.round(ref, 6).tolist()}); a planar finger "
                "needs parallel flexion axes: lock the out-of-plane joint (locked={...}) "
                "or fix its <axis>",
                joint=j,
            )
