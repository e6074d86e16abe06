"""Quasi-static equilibrium of a finger under tendon force and external wrenches.

The forward model the estimators are tested against: given the tendon force ``f`` and
the loads on the phalanges, find the posture ``q`` where the finger settles.

Balance, in generalised forces on the independent coordinates ``q`` [N m]::

    R(q) = r f - E(q) - G(q) + Q(q),       Q(q) = sum_k J_k(q)^T W_k         (1)

* ``r f``: the tendon (moment arms ``r`` [m] times tendon force ``f`` [N]);
* ``E(q)``: the springs, positive when they pull the finger open
  (:mod:`handmodel.terms.elastic`);
* ``G(q)``: gravity with Pinocchio's sign (the torque needed to *hold* the posture);
  gravity's own generalised force is ``-G``;
* ``Q(q)``: the generalised force of the external wrenches ``W_k`` acting **on** the
  finger: a force ``F_k`` at a point fixed to phalanx ``k`` plus a pure moment ``M_k``
  about the flexion axis. ``J_k`` is the reduced Jacobian of that point (translational
  rows) and of the phalanx's rotation (rotational rows).

Without joint stops the equilibrium is ``R(q) = 0``, i.e. ``E + G - r f = Q``: the net
generalised force on the finger vanishes. It matches the estimators' convention
``r f - E - G = J_r^T lambda`` when the only loads are normal contact forces: a phalanx
pushing on the object with ``lambda_k >= 0`` along its palmar normal ``n_k`` feels the
reaction ``W_k = -lambda_k n_k``, so ``Q = -J_r^T lambda``
(:meth:`Loads.from_contact_forces`).

Joint limits are stops: a coordinate at its lower limit ``l`` may carry a stop reaction
``rho >= 0`` (pushing it up), at its upper limit ``u`` a reaction ``rho <= 0``, and
``R(q) + rho = 0``. This is a box-constrained (mixed complementarity) problem, solved by
an active-set projected Newton method, vectorised over many cases at once. Cases that do
not meet the tolerance are reported in :attr:`Equilibrium.converged`, never returned as
converged.

The Newton matrix ``dR/dq`` combines the elastic field's analytic ``stiffness`` with a
forward finite difference of the load and gravity terms through the finger's batched
kinematics (refreshed when a step had to be shortened or progress is slow, and updated
by Broyden's secant formula in between); convergence is checked on ``R`` itself, not on
the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_batch, as_samples, as_vectors, check_finite, unbatch
from ..exceptions import InputError, ParameterError, SolverError
from ..model.finger import Finger
from ..terms.elastic import ElasticField, field_size
from ..terms.transmission import Transmission

#: The demo's load: tendon force [N] and true normal force per phalanx [N].

__all__ = ["Equilibrium", "EquilibriumProblem", "Loads", "QuasiStaticSolver"]


def _per_phalanx(x, N: int, m: int, width: int | None, name: str) -> np.ndarray:
    """Broadcast a load array to (N, m, width) or (N, m), naming the argument on error."""
    shape = (N, m) if width is None else (N, m, width)
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be numeric", name) from e
    try:
        out = np.array(np.broadcast_to(arr, shape))
    except ValueError:
        single = "(m,)" if width is None else f"(m, {width})"
        raise InputError(
            f"{name} has shape {arr.shape}; give {single} for all cases or "
            f"{shape[:1] + shape[1:]} per case (m = {m} phalanges)",
            name,
        ) from None
    check_finite(out, name)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Loads:
    """External loads **on** the phalanges of a finger, for N cases.

    Every phalanx ``k`` carries one force at one point plus one pure moment (zero by
    default). The force is split into a part fixed in the phalanx frame (a follower
    load, as a contact force normal or tangential to the phalanx) and a part fixed in
    the base frame (a dead load, as a weight).

    Attributes:
        force: (N, m, 3) force on each phalanx in its link frame [N] (follower).
        point: (N, m, 3) point of application in the link frame [m].
        moment: (N, m) pure moment on each phalanx about the finger's flexion axis
            ``finger.flexion_axis`` [N m]; positive in the sense that flexes the finger.
        base_force: (N, m, 3) force on each phalanx in the base frame [N] (dead load),
            applied at the same point.
    """

    force: np.ndarray
    point: np.ndarray
    moment: np.ndarray
    base_force: np.ndarray

    def __post_init__(self) -> None:
        f = np.asarray(self.force, dtype=float)
        if f.ndim != 3 or f.shape[2] != 3:
            raise InputError(f"force must have shape (N, m, 3), got {f.shape}", "force")
        N, m = f.shape[:2]
        for name, width in (("force", 3), ("point", 3), ("moment", None), ("base_force", 3)):
            object.__setattr__(self, name, _per_phalanx(getattr(self, name), N, m, width, name))

    @property
    def size(self) -> int:
        """Number of cases N."""
        return self.force.shape[0]

    @property
    def m(self) -> int:
        """Number of phalanges."""
        return self.force.shape[1]

    @classmethod
    def zeros(cls, finger: Finger, N: int = 1) -> Loads:
        """No load on any phalanx (points at the default contact points)."""
        pts = np.array([c.point for c in finger.contacts])
        return cls(np.zeros((N, finger.m, 3)), pts, np.zeros((N, finger.m)), 0.0)

    @classmethod
    def create(
        cls,
        finger: Finger,
        force=0.0,
        point=None,
        moment=0.0,
        base_force=0.0,
        N: int | None = None,
    ) -> Loads:
        """Loads from arrays that broadcast to one row per phalanx (see the attributes).

        Args:
            finger: The finger (for its phalanges and default contact points).
            force: (m, 3) or (N, m, 3) follower force on each phalanx, link frame [N].
            point: (m, 3) or (N, m, 3) points, link frame [m]; default: the finger's
                contact points (the phalanx midpoints unless configured otherwise).
            moment: (m,) or (N, m) moments about the flexion axis [N m].
            base_force: (m, 3) or (N, m, 3) dead forces, base frame [N].
            N: Number of cases; default: inferred from the arrays.
        """
        m = finger.m
        if point is None:
            point = np.array([c.point for c in finger.contacts])
        arrays = [np.asarray(a, dtype=float) for a in (force, point, moment, base_force)]
        if N is None:
            cand = [a.shape[0] for a in arrays[:2] + arrays[3:] if a.ndim == 3]
            cand += [arrays[2].shape[0]] if arrays[2].ndim == 2 else []
            N = max(cand) if cand else 1
        return cls(
            _per_phalanx(arrays[0], N, m, 3, "force"),
            _per_phalanx(arrays[1], N, m, 3, "point"),
            _per_phalanx(arrays[2], N, m, None, "moment"),
            _per_phalanx(arrays[3], N, m, 3, "base_force"),
        )

    @classmethod
    def from_contact_forces(
        cls, finger: Finger, normal, tangential=0.0, moment=0.0, point=None
    ) -> Loads:
        """Loads from the forces the phalanges exert **on the object** (the estimators'
        and the paper's ``f_ext`` convention), converted to the reactions on the finger.

        Phalanx ``k`` pushes on the object with ``normal_k n_k + tangential_k u_k`` (``n_k``
        its contact direction, ``u_k`` the unit vector along it toward the tip), and with
        a moment ``moment_k`` about the flexion axis; the finger feels the opposite.

        Args:
            finger: The finger.
            normal: (m,) or (N, m) normal force on the object [N] (``lambda``).
            tangential: (m,) or (N, m) tangential force on the object, toward the tip [N].
            moment: (m,) or (N, m) moment on the object about the flexion axis [N m].
            point: (m, 3) or (N, m, 3) contact points, link frame [m]; default: the
                finger's contact points.
        """
        lam = np.asarray(normal, dtype=float)
        t = np.asarray(tangential, dtype=float)
        M = np.asarray(moment, dtype=float)
        N = max([a.shape[0] for a in (lam, t, M) if a.ndim == 2] or [1])
        m = finger.m
        lam = _per_phalanx(lam, N, m, None, "normal")
        t = _per_phalanx(t, N, m, None, "tangential")
        M = _per_phalanx(M, N, m, None, "moment")
        n_loc = np.array([c.direction for c in finger.contacts])
        u_loc = finger.phalanx_directions
        on_object = lam[..., None] * n_loc + t[..., None] * u_loc
        return cls.create(finger, -on_object, point, -M, 0.0, N=N)

    def take(self, index) -> Loads:
        """The loads of a subset of cases (already validated: no checks repeated)."""
        out = object.__new__(Loads)
        for name in ("force", "point", "moment", "base_force"):
            object.__setattr__(out, name, getattr(self, name)[index])
        return out

    def on_object(self, finger: Finger) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The follower loads as forces the phalanges exert on the object, split along
        each contact normal and the phalanx direction: ``(normal, tangential, moment)``,
        each (N, m) [N, N, N m] (the inverse of :meth:`from_contact_forces`; dead loads
        are not included)."""
        n_loc = np.array([c.direction for c in finger.contacts])
        u_loc = finger.phalanx_directions
        F = -self.force
        return (
            np.einsum("nkc,kc->nk", F, n_loc),
            np.einsum("nkc,kc->nk", F, u_loc),
            -self.moment,
        )


@dataclass(frozen=True)
class EquilibriumProblem:
    """The equilibrium to solve for N cases, before solving.

    Attributes:
        f: (N,) tendon force [N].
        loads: External loads on the phalanges.
        g: (N, 3) gravity in the base frame [m/s^2], or ``None`` (no gravity).
        q0: (N, n) initial guess [rad], inside the joint limits.
        single: The input was one case; results are returned unbatched.
    """

    f: np.ndarray
    loads: Loads
    g: np.ndarray | None
    q0: np.ndarray
    single: bool = False

    @property
    def size(self) -> int:
        """Number of cases N."""
        return len(self.f)


@dataclass(frozen=True)
class Equilibrium:
    """Equilibrium postures, with what it takes to check them.

    Arrays have a leading case axis N, dropped when a single case was given.

    Attributes:
        q: (N, n) posture [rad], inside the joint limits.
        residual: (N, n) net generalised force on the finger ``R(q) = r f - E - G + Q``
            [N m], stops excluded. Zero on free coordinates at equilibrium; at a stop it
            pushes into the stop.
        reaction: (N, n) generalised force of the joint stops, ``-R`` on coordinates at a
            stop and 0 elsewhere [N m] (>= 0 at a lower limit, <= 0 at an upper one).
        at_limit: (N, n) -1 at the lower limit carrying a reaction, +1 at the upper, 0 free.
        converged: (N,) the case meets the tolerance (see :meth:`check`).
        iterations: (N,) Newton iterations used.
        tol: Tolerance the solve was run with [N m].
    """

    q: np.ndarray
    residual: np.ndarray
    reaction: np.ndarray
    at_limit: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    tol: float
    lower: np.ndarray = field(repr=False, default=None)
    upper: np.ndarray = field(repr=False, default=None)

    @property
    def stationarity(self) -> np.ndarray:
        """(N, n) ``R + reaction`` [N m]: zero at an equilibrium with stops."""
        return self.residual + self.reaction

    @property
    def max_residual(self) -> np.ndarray:
        """(N,) largest ``|R + reaction|`` [N m]."""
        return np.max(np.abs(self.stationarity), axis=-1)

    @property
    def interior(self) -> np.ndarray:
        """(N,) no coordinate rests on a stop: the balance ``R(q) = 0`` holds as is."""
        return ~np.any(self.at_limit != 0, axis=-1)

    def check(self, tol: float | None = None) -> np.ndarray:
        """Recheck every case from the stored arrays.

        A case passes when ``|R + reaction| <= tol`` on every coordinate, the reaction
        is zero on free coordinates and has the sign of its stop (>= 0 at a lower limit,
        <= 0 at an upper one), and ``q`` is inside the limits.

        Returns:
            (N,) bools (a bool for a single case).
        """
        tol = self.tol if tol is None else float(tol)
        q = np.atleast_2d(self.q)
        rho = np.atleast_2d(self.reaction)
        lim = np.atleast_2d(self.at_limit)
        ok = np.max(np.abs(np.atleast_2d(self.stationarity)), axis=-1) <= tol
        ok &= np.all(np.where(lim == 0, np.abs(rho) <= tol, True), axis=-1)
        ok &= np.all(np.where(lim < 0, rho >= -tol, True), axis=-1)
        ok &= np.all(np.where(lim > 0, rho <= tol, True), axis=-1)
        if self.lower is not None:
            ok &= np.all((q >= self.lower - 1e-12) & (q <= self.upper + 1e-12), axis=-1)
        return bool(ok[0]) if np.ndim(self.q) == 1 else ok


class QuasiStaticSolver:
    """Batched quasi-static equilibrium ``r f - E(q) - G(q) + Q(q) = 0`` within limits.

    Args:
        finger: The finger.
        elastic: Its elastic field (needs ``torque`` and ``stiffness``); ``None``: no
            springs.
        transmission: Tendon moment arms ``r`` (n,) [m], or a :class:`Transmission`.
        tol: Convergence tolerance on the net generalised force [N m] (absolute).
        max_iter: Newton iterations per case.
        fd_step: Finite-difference step [rad] for the load and gravity terms of the
            Newton matrix.
        chunk: Cases solved together (bounds memory: the kinematics of
            ``chunk * (n + 1)`` postures are held at once).

    Raises:
        ParameterError: Sizes that do not match the finger, or bad settings.
    """

    def __init__(
        self,
        finger: Finger,
        elastic: ElasticField | None,
        transmission,
        *,
        tol: float = 1e-12,
        max_iter: int = 100,
        fd_step: float = 1e-7,
        chunk: int = 1000,
    ) -> None:
        tr = transmission if isinstance(transmission, Transmission) else Transmission(transmission)
        if tr.n != finger.n:
            raise ParameterError(
                f"transmission has {tr.n} moment arms but the finger has {finger.n} "
                f"coordinates {list(finger.coordinate_names)}"
            )
        if elastic is not None and field_size(elastic) not in (1, finger.n):
            raise ParameterError(
                f"the elastic field is defined for {field_size(elastic)} coordinates but the "
                f"finger has {finger.n} {list(finger.coordinate_names)}"
            )
        for name, v in (("tol", tol), ("fd_step", fd_step)):
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a positive number, got {v}")
        if int(max_iter) < 1 or int(chunk) < 1:
            raise ParameterError("max_iter and chunk must be >= 1")
        self.finger = finger
        self.elastic = elastic
        self.transmission = tr
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.fd_step = float(fd_step)
        self.chunk = int(chunk)
        self.lower = np.asarray(finger.lower, float)
        self.upper = np.asarray(finger.upper, float)
        self._bodies = _phalanx_bodies(finger)
        self._gravity_from_bodies = self._bodies_match_gravity()

    # ------------------------------------------------------------------ model terms
    def _bodies_match_gravity(self) -> bool:
        """Whether gravity as weights at the phalanx centres of mass equals Pinocchio's
        ``G(q)`` (true unless mass sits on links that are not phalanges)."""
        fg = self.finger
        lo = np.where(np.isfinite(self.lower), self.lower, -1.0)
        hi = np.where(np.isfinite(self.upper), self.upper, 1.0)
        q = lo + (hi - lo) * np.array([[0.3], [0.7]])
        g = np.array([0.0, 0.0, -9.81])
        ref = -fg.gravity(q, g)
        mine = self._weights(q, np.tile(g, (2, 1)))
        return bool(np.allclose(mine, ref, rtol=1e-10, atol=1e-14))

    def _weights(self, q: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Generalised force of the weights on the phalanges [N m] (that is ``-G``)."""
        _, rot, jac = self.finger.kinematics(q)
        F, mom = self._weight_wrench(rot, g)
        return _generalise(F, mom, jac)

    def _weight_wrench(self, rot, g):
        """Weights as forces (N, m, 3) and moments about the link origins (N, m, 3)."""
        mass, com = self._bodies
        F = mass[None, :, None] * g[:, None, :]
        r = _rotate(rot, np.broadcast_to(com, F.shape))
        return F, _cross(r, F)

    def _external(self, q, loads: Loads, g) -> np.ndarray:
        """``Q(q) - G(q)``: loads plus gravity, generalised [N m].

        Every wrench is reduced to a force and a moment about its phalanx's link frame
        origin, ``Q = sum_k J_lin,k^T F_k + J_ang,k^T (r_k x F_k + M_k a)``, with ``J_lin``,
        ``J_ang`` the link frame Jacobians of :meth:`Finger.kinematics`.
        """
        fg = self.finger
        _, rot, jac = fg.kinematics(q)
        weights = g is not None and self._gravity_from_bodies
        # rotate the load points, the follower forces (and the centres of mass) at once
        cols = [loads.point, loads.force]
        if weights:
            mass, com = self._bodies
            cols.append(np.broadcast_to(com, loads.point.shape))
        V = rot @ np.stack(cols, axis=-1)
        r, F = V[..., 0], V[..., 1] + loads.base_force
        mom = _cross(r, F) + loads.moment[..., None] * fg.flexion_axis
        if weights:
            Fw = mass[None, :, None] * g[:, None, :]
            F, mom = F + Fw, mom + _cross(V[..., 2], Fw)
        out = _generalise(F, mom, jac)
        if g is not None and not self._gravity_from_bodies:
            out = out - fg.gravity(q, g)
        return out

    def _elastic(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.finger.n
        if self.elastic is None:
            return np.zeros_like(q), np.zeros((len(q), n, n))
        E = np.asarray(self.elastic.torque(q), float).reshape(q.shape)
        K = np.asarray(self.elastic.stiffness(q), float).reshape(len(q), n, n)
        return E, K

    def _evaluate(self, q, f, loads: Loads, g, fd: bool):
        """Residual ``R``, external part ``X = Q - G``, spring stiffness ``dE/dq`` and,
        with ``fd``, the forward difference ``dX/dq`` (N, n, n)."""
        N, n = q.shape
        E, Kel = self._elastic(q)
        rf = f[:, None] * self.transmission.r
        if not fd:
            X = self._external(q, loads, g)
            return rf - E + X, X, Kel, None
        h = self.fd_step
        qs = np.concatenate([q] + [q + h * np.eye(n)[b] for b in range(n)])
        rep = np.tile(np.arange(N), n + 1)
        ext = self._external(qs, loads.take(rep), None if g is None else g[rep])
        ext = ext.reshape(n + 1, N, n)
        dX = (ext[1:] - ext[0]).transpose(1, 2, 0) / h  # (N, n_out, n_in)
        return rf - E + ext[0], ext[0], Kel, dX

    def _residual_and_jacobian(self, q, f, loads: Loads, g, jacobian: bool = True):
        R, _, Kel, dX = self._evaluate(q, f, loads, g, jacobian)
        return R, (None if dX is None else dX - Kel)

    # ------------------------------------------------------------------ public terms
    def residual(self, q, f, loads: Loads | None = None, g=None) -> np.ndarray:
        """Net generalised force on the finger ``R(q) = r f - E - G + Q`` [N m].

        Args:
            q: (n,) or (N, n) postures [rad].
            f: Tendon force [N], scalar or (N,).
            loads: Loads on the phalanges (one case, or N); ``None``: none.
            g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None``: none.
        """
        arr, single = as_batch(q, self.finger.n, "q")
        f_arr, loads, g_arr = self._inputs(len(arr), f, loads, g)
        R, _ = self._residual_and_jacobian(arr, f_arr, loads, g_arr, jacobian=False)
        return R[0] if single else R

    def jacobian(self, q, f, loads: Loads | None = None, g=None) -> np.ndarray:
        """The Newton matrix ``dR/dq`` [N m/rad] as the solver forms it when it refreshes
        it: the elastic field's analytic stiffness plus a forward difference of the load
        and gravity terms (between refreshes the solver updates the latter by Broyden's
        formula). (n, n) or (N, n, n); ``[i, j]`` is ``dR_i/dq_j``."""
        arr, single = as_batch(q, self.finger.n, "q")
        f_arr, loads, g_arr = self._inputs(len(arr), f, loads, g)
        _, J = self._residual_and_jacobian(arr, f_arr, loads, g_arr)
        return J[0] if single else J

    def _inputs(self, N: int, f, loads, g):
        f_arr = as_samples(f, N, "f")
        if loads is None:
            loads = Loads.zeros(self.finger, N)
        elif not isinstance(loads, Loads):
            raise InputError("loads must be a Loads (see Loads.create)", "loads")
        if loads.m != self.finger.m:
            raise InputError(
                f"loads are given for {loads.m} phalanges but the finger has {self.finger.m}",
                "loads",
            )
        if loads.size == 1 and N > 1:
            loads = loads.take(np.zeros(N, int))
        elif loads.size != N:
            raise InputError(
                f"loads hold {loads.size} cases but there are {N}; give one or {N}", "loads"
            )
        g_arr = None if g is None else as_vectors(g, N, "g")
        return f_arr, loads, g_arr

    # ------------------------------------------------------------------ build, solve
    def build(self, f, loads: Loads | None = None, g=None, q0=None) -> EquilibriumProblem:
        """Assemble the cases to solve.

        Args:
            f: Tendon force [N], scalar or (N,).
            loads: Loads on the phalanges (one case or N); ``None``: free closure.
            g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None``: none.
            q0: (n,) or (N, n) initial guesses [rad], clipped into the limits;
                default: the middle of the joint ranges.

        Raises:
            InputError: Inconsistent sizes, or NaN/inf in an input.
        """
        sizes = [np.size(f)] if np.ndim(f) else []
        if loads is not None and isinstance(loads, Loads):
            sizes.append(loads.size)
        if g is not None and np.ndim(g) == 2:
            sizes.append(np.shape(g)[0])
        if q0 is not None and np.ndim(q0) == 2:
            sizes.append(np.shape(q0)[0])
        N = max(sizes) if sizes else 1
        single = not sizes or (N == 1 and np.ndim(f) == 0 and (q0 is None or np.ndim(q0) == 1))
        f_arr, loads, g_arr = self._inputs(N, f, loads, g)
        if q0 is None:
            lo = np.where(np.isfinite(self.lower), self.lower, -np.pi)
            hi = np.where(np.isfinite(self.upper), self.upper, np.pi)
            start = np.tile((lo + hi) / 2, (N, 1))
        else:
            start = as_vectors(q0, N, "q0", self.finger.n)
        start = np.clip(start, self.lower, self.upper)
        return EquilibriumProblem(f_arr, loads, g_arr, start, single)

    def solve(self, problem: EquilibriumProblem) -> Equilibrium:
        """Solve the equilibria by active-set projected Newton with a backtracking line
        search on the largest stationarity violation.

        Non-converged cases keep the last iterate, with ``converged`` False.
        """
        N, n = problem.size, self.finger.n
        q = problem.q0.copy()
        R = np.zeros((N, n))
        iters = np.zeros(N, int)
        for s in range(0, N, self.chunk):
            idx = np.arange(s, min(N, s + self.chunk))
            q[idx], R[idx], iters[idx] = self._solve_chunk(
                q[idx],
                problem.f[idx],
                problem.loads.take(idx),
                None if problem.g is None else problem.g[idx],
            )
        active = self._active(q, R)
        reaction = np.where(active != 0, -R, 0.0)
        viol = np.where(active != 0, 0.0, np.abs(R)).max(axis=1)
        converged = viol <= self.tol
        result = Equilibrium(
            q=q,
            residual=R,
            reaction=reaction,
            at_limit=active,
            converged=converged,
            iterations=iters,
            tol=self.tol,
            lower=self.lower,
            upper=self.upper,
        )
        return unbatch(result, keep=("lower", "upper")) if problem.single else result

    def equilibrium(self, f, loads: Loads | None = None, g=None, q0=None) -> Equilibrium:
        """Build and solve in one call (see :meth:`build`)."""
        return self.solve(self.build(f, loads, g, q0))

    def free_closure(self, f, g=None, q0=None) -> Equilibrium:
        """The free closure ``q*(f)``: the posture with no external load [rad]."""
        return self.equilibrium(f, None, g, q0)

    # ------------------------------------------------------------------ internals
    def _active(self, q: np.ndarray, R: np.ndarray) -> np.ndarray:
        """-1 / +1 where a coordinate rests on its lower / upper stop and the net force
        pushes into it; 0 elsewhere."""
        at_lo = (q <= self.lower) & (R <= 0)
        at_hi = (q >= self.upper) & (R >= 0)
        return np.where(at_lo, -1, np.where(at_hi, 1, 0)).astype(np.int8)

    def _violation(self, q, R) -> np.ndarray:
        return np.where(self._active(q, R) != 0, 0.0, np.abs(R)).max(axis=1)

    def _solve_chunk(self, q, f, loads: Loads, g):
        """Damped projected Newton on one chunk of cases.

        The Newton matrix is ``K = dX/dq - dE/dq``: the springs' analytic stiffness at
        every iterate, and the load and gravity part ``dX/dq`` by forward differences at
        the start, after a step the line search had to shorten, and when convergence is
        slow; after a full step it is updated by Broyden's rank-one secant formula from
        the change of ``X`` (which costs no extra kinematics). The step solves
        ``(-K + mu s I) dq = R`` on the free coordinates (``s`` the size of ``K``). Newton
        (``mu = 0``) with a backtracking line search comes first; a case whose line search
        fails switches to pseudo-transient continuation: ``mu`` starts at 1 and follows
        the violation (``mu <- mu v_new / v_old``), every step is taken, so the iterates
        follow the relaxation ``dq/dt = R(q)`` toward a stable equilibrium and turn into
        Newton steps as ``mu`` falls.
        """
        N, n = q.shape
        iters = np.zeros(N, int)
        mu = np.zeros(N)
        ptc = np.zeros(N, bool)
        R, X, Kel, dX = self._evaluate(q, f, loads, g, True)
        todo = np.flatnonzero(self._violation(q, R) > self.tol)
        eye = np.eye(n)
        for it in range(self.max_iter):
            if len(todo) == 0:
                break
            qa, Ra, Xa, Da, Ka = q[todo], R[todo], X[todo], dX[todo], Kel[todo]
            fa, la = f[todo], loads.take(todo)
            ga = None if g is None else g[todo]
            act = self._active(qa, Ra) != 0
            M = Ka - Da  # -K
            size = np.abs(M).max(axis=(1, 2))
            M = M + (mu[todo] * np.where(size > 0, size, 1.0))[:, None, None] * eye
            A = np.where(act[:, :, None] | act[:, None, :], 0.0, M) + act[:, :, None] * eye
            dq = _solve_batched(A, np.where(act, 0.0, Ra))
            v0 = self._violation(qa, Ra)
            step = np.ones(len(todo))
            q_new = np.clip(qa + dq, self.lower, self.upper)
            R_new, X_new, K_new, _ = self._evaluate(q_new, fa, la, ga, False)
            v_new = self._violation(q_new, R_new)
            pending = np.flatnonzero((v_new > (1 - 1e-4) * v0) & ~ptc[todo])
            shortened = pending
            for _ls in range(12):
                if len(pending) == 0:
                    break
                step[pending] *= 0.5
                qp = np.clip(
                    qa[pending] + step[pending, None] * dq[pending], self.lower, self.upper
                )
                Rp, Xp, Kp, _ = self._evaluate(
                    qp, fa[pending], la.take(pending), None if ga is None else ga[pending], False
                )
                q_new[pending], R_new[pending], X_new[pending], K_new[pending] = qp, Rp, Xp, Kp
                v_new[pending] = self._violation(qp, Rp)
                better = v_new[pending] <= (1 - 1e-4 * step[pending]) * v0[pending]
                pending = pending[~better]
            # pseudo-transient cases take every step and adapt their damping
            cont = ptc[todo]
            taken = np.flatnonzero(cont)
            pending = np.setdiff1d(pending, taken)
            mu_a = mu[todo]
            mu_a[taken] = np.clip(
                mu_a[taken] * v_new[taken] / np.maximum(v0[taken], 1e-300), 0.0, 1e8
            )
            mu_a[taken] = np.where(mu_a[taken] < 1e-8, 0.0, mu_a[taken])
            # a Newton case whose line search failed stays put and switches over
            failed = pending
            q_new[failed], R_new[failed], X_new[failed], K_new[failed] = (
                qa[failed],
                Ra[failed],
                Xa[failed],
                Ka[failed],
            )
            v_new[failed] = v0[failed]
            mu_a[failed] = 1.0
            cont[failed] = True
            mu[todo], ptc[todo] = mu_a, cont
            # Broyden update of dX/dq along the step actually taken
            s_ = q_new - qa
            ss = np.einsum("ni,ni->n", s_, s_)
            y = X_new - Xa - np.einsum("nij,nj->ni", Da, s_)
            D_new = (
                Da
                + np.where(ss[:, None, None] > 0, y[:, :, None] * s_[:, None, :], 0.0)
                / (np.where(ss > 0, ss, 1.0)[:, None, None])
            )
            slow = np.flatnonzero(v_new > 0.1 * v0) if it else np.zeros(0, int)
            refresh = np.union1d(shortened, slow)
            if len(refresh):
                r_ = refresh
                R_new[r_], X_new[r_], K_new[r_], D_new[r_] = self._evaluate(
                    q_new[r_], fa[r_], la.take(r_), None if ga is None else ga[r_], True
                )
            q[todo], R[todo], X[todo], Kel[todo], dX[todo] = q_new, R_new, X_new, K_new, D_new
            iters[todo] += 1
            todo = todo[v_new > self.tol]
        return q, R, iters


def _rotate(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, m, 3, 3) rotations applied to (N, m, 3) vectors."""
    return (rot @ v[..., None])[..., 0]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _generalise(F: np.ndarray, mom: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """``sum_k J_lin,k^T F_k + J_ang,k^T mom_k`` for (N, m, 6, n) link Jacobians."""
    N, m, _, n = jac.shape
    w = np.concatenate([F, mom], axis=-1).reshape(N, 1, 6 * m)
    return (w @ jac.reshape(N, 6 * m, n))[:, 0, :]


def _solve_batched(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve each ``A[s] x = b[s]``; singular systems get the least-squares step."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return np.einsum("nij,nj->ni", np.linalg.pinv(A), b)


def _phalanx_bodies(finger: Finger) -> tuple[np.ndarray, np.ndarray]:
    """(m,) mass [kg] and (m, 3) centre of mass in the link frame [m] of each phalanx
    body (Pinocchio's, fixed children merged)."""
    import pinocchio as pin

    model = finger.model
    mass, com = [], []
    for p in finger.phalanx_info:
        inertia = model.inertias[model.getJointId(p.joint)]
        placement = model.frames[model.getFrameId(p.link, pin.BODY)].placement
        mass.append(float(inertia.mass))
        com.append(placement.actInv(np.asarray(inertia.lever, float)))
    return np.array(mass), np.array(com)


def equilibrium(finger, elastic, transmission, f, forces, g, q0=None) -> np.ndarray:
    """Posture where ``r f - E(q) - G(q) = J_r^T(q) forces`` (contacts at the default
    points, along the default directions), within the joint limits, by the batched
    quasi-static solver (:class:`handmodel.sim.QuasiStaticSolver`).

    Raises:
        SolverError: No equilibrium off the joint stops to 1e-12 N m.
    """

    forces = np.asarray(forces, float)
    solver = QuasiStaticSolver(finger, elastic, transmission, tol=1e-12)
    loads = Loads.from_contact_forces(finger, forces)
    eq = solver.equilibrium(f, loads, g, q0)
    if not (eq.converged and eq.interior):
        raise SolverError(
            f"no equilibrium off the joint stops for f = {f} N and forces {forces} N "
            f"(residual {eq.max_residual:.2e} N m, at a stop: {eq.at_limit.tolist()})"
        )
    return eq.q
