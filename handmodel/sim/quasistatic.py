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

import numpy as np

from .._validation import as_batch, as_samples, as_vectors, unbatch
from ..exceptions import InputError, ParameterError, SolverError
from ..model.finger import Finger
from ..terms.elastic import ElasticField, field_size
from ..terms.transmission import Transmission
from ._batched import cross, generalise, rotate, solve_batched
from .loads import Loads
from .problem import Equilibrium, EquilibriumProblem

__all__ = ["Equilibrium", "EquilibriumProblem", "Loads", "QuasiStaticSolver", "equilibrium"]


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
        return generalise(F, mom, jac)

    def _weight_wrench(self, rot, g):
        """Weights as forces (N, m, 3) and moments about the link origins (N, m, 3)."""
        mass, com = self._bodies
        F = mass[None, :, None] * g[:, None, :]
        r = rotate(rot, np.broadcast_to(com, F.shape))
        return F, cross(r, F)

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
        mom = cross(r, F) + loads.moment[..., None] * fg.flexion_axis
        if weights:
            Fw = mass[None, :, None] * g[:, None, :]
            F, mom = F + Fw, mom + cross(V[..., 2], Fw)
        out = generalise(F, mom, jac)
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
        N, single = _case_count(f, loads, g, q0)
        f_arr, loads, g_arr = self._inputs(N, f, loads, g)
        return EquilibriumProblem(f_arr, loads, g_arr, self._start(q0, N), single)

    def _start(self, q0, N: int) -> np.ndarray:
        """(N, n) initial guesses inside the limits: ``q0``, else mid-range [rad]."""
        if q0 is None:
            lo = np.where(np.isfinite(self.lower), self.lower, -np.pi)
            hi = np.where(np.isfinite(self.upper), self.upper, np.pi)
            start = np.tile((lo + hi) / 2, (N, 1))
        else:
            start = as_vectors(q0, N, "q0", self.finger.n)
        return np.clip(start, self.lower, self.upper)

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
            dq = solve_batched(A, np.where(act, 0.0, Ra))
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


def _case_count(f, loads, g, q0) -> tuple[int, bool]:
    """The number of cases N the inputs of :meth:`QuasiStaticSolver.build` describe,
    and whether they describe one unbatched case."""
    sizes = _batch_sizes(f, loads, g, q0)
    N = max(sizes) if sizes else 1
    unbatched = np.ndim(f) == 0 and (q0 is None or np.ndim(q0) == 1)
    return N, not sizes or (N == 1 and unbatched)


def _batch_sizes(f, loads, g, q0) -> list[int]:
    """The case counts of the batched inputs (none for scalars and single vectors)."""
    sizes = [np.size(f)] if np.ndim(f) else []
    sizes += [loads.size] if isinstance(loads, Loads) else []
    return sizes + [np.shape(x)[0] for x in (g, q0) if x is not None and np.ndim(x) == 2]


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
