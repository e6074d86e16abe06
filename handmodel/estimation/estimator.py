"""Contact force estimation from posture and tendon force (paper eq. 6 and 17-19).

A finger at posture ``q`` under tendon force ``f`` is in quasi-static balance::

    J_r^T(q) lambda = tau,      tau = r f - E(q) - G(q)                     (eq. 14)

with ``J_r^T`` the contact map of :meth:`Finger.reduced_jacobian` and ``lambda`` the
normal force each phalanx exerts on the object [N]. The estimator computes ``tau`` from
the model and recovers ``lambda``:

* ``"paper"``: ``lambda = [J_r^{-T} tau]^+`` (eq. 19), clipping negative components;
* ``"nnls"``: ``min ||J_r^T lambda - tau||`` subject to ``lambda >= 0``, the sign
  constraint inside the solve (scipy's NNLS);
* ``"pinv"``: the naive baseline of eq. (6): full planar wrenches (two force components
  and a moment) on every phalanx, minimum-norm by Moore-Penrose pseudo-inverse, with the
  moment scaled by a characteristic length. It reproduces the paper's Fig. 3 failure.

Build and solve are separate: :meth:`ContactEstimator.build` returns the
:class:`EstimationProblem` (matrices, torques, conditioning) for inspection, and
:meth:`ContactEstimator.solve` returns an :class:`Estimate` that reports its residual and
per-sample validity.
"""

from __future__ import annotations

import numpy as np

from .. import _linalg
from .._validation import as_batch, as_samples, as_vectors, unbatch
from ..exceptions import InputError, ParameterError
from ..model.finger import Finger
from ..terms.elastic import ElasticField, field_size
from ..terms.transmission import Transmission
from .problem import Estimate, EstimationProblem

#: Estimation methods; ``friction_cone`` and ``located`` relax H2* and H1*
#: (:mod:`handmodel.estimation.friction`, :mod:`handmodel.estimation.located`).
METHODS = ("friction_cone", "located", "nnls", "paper", "pinv")


class ContactEstimator:
    """Estimate the normal contact force on each phalanx of a finger.

    Args:
        finger: The finger model.
        elastic: Its elastic field ``E(q)`` (e.g. :class:`~handmodel.SoftHandLigament`);
            ``None`` for no springs.
        transmission: Tendon moment arms ``r`` (n,) [m], or a
            :class:`~handmodel.Transmission`.
        method: ``"paper"`` (eq. 19, default), ``"nnls"``, ``"pinv"``,
            ``"friction_cone"`` (H2: forces inside friction cones, least tangential;
            :mod:`handmodel.estimation.friction`) or ``"located"`` (H1: contact detection and
            location on the palmar surface; :mod:`handmodel.estimation.located`).
        max_condition: Contact maps with a larger condition number are flagged.
        characteristic_length: For ``"pinv"``: the length [m] that scales moments
            against forces in the minimum norm (default: mean phalanx length).
        clip_tol: Components of ``raw`` above ``-clip_tol`` [N] are not reported as
            clipped (round-off).
        friction: Friction coefficient ``mu`` >= 0 of the linearised cone
            ``|lambda_t| <= mu lambda_n``: required by ``"friction_cone"``; for
            ``"located"``, ``None`` keeps the forces normal.
        surfaces: ``{link: PhalanxSurface | (start, end)}`` overriding the palmar
            segments read from the collision geometry
            (:func:`handmodel.estimation.relaxed.phalanx_surfaces`).
        fit_tolerance: For ``"located"``: torque residual, relative to the larger of
            ``|tau|`` and ``|r f|``, under which a contact model explains a sample
            (raise it for measured data to the relative accuracy of the torques).
        criterion: For ``"located"``: ``"parameters"`` (fewest parameters, then
            closest to H1*/H2*) or ``"contacts"`` (fewest contacts first).

    Raises:
        ParameterError: Unknown method, or parameters whose size does not match the
            finger's coordinates.
    """

    def __init__(
        self,
        finger: Finger,
        elastic: ElasticField | None = None,
        transmission=None,
        method: str = "paper",
        *,
        max_condition: float = 1e6,
        characteristic_length: float | None = None,
        clip_tol: float = 1e-9,
        friction: float | None = None,
        surfaces=None,
        fit_tolerance: float = 1e-6,
        criterion: str = "parameters",
    ) -> None:
        if method not in METHODS:
            raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        if transmission is None:
            raise ParameterError(
                "give the tendon moment arms: transmission=r with r of shape "
                f"({finger.n},) [m], one per coordinate {list(finger.coordinate_names)}"
            )
        tr = transmission if isinstance(transmission, Transmission) else Transmission(transmission)
        if tr.n != finger.n:
            raise ParameterError(
                f"transmission has {tr.n} moment arms but the finger has {finger.n} "
                f"coordinates {list(finger.coordinate_names)}"
            )
        if elastic is not None:
            size = field_size(elastic)
            if size not in (1, finger.n):
                raise ParameterError(
                    f"the elastic field is defined for {size} coordinates but the finger has "
                    f"{finger.n} {list(finger.coordinate_names)}"
                )
        if not (max_condition > 1):
            raise ParameterError(f"max_condition must be > 1, got {max_condition}")
        self.finger = finger
        self.elastic = elastic
        self.transmission = tr
        self.method = method
        self.max_condition = float(max_condition)
        lengths = [p.length for p in finger.phalanx_info]
        self.characteristic_length = float(
            characteristic_length if characteristic_length is not None else np.mean(lengths)
        )
        if not self.characteristic_length > 0:
            raise ParameterError("characteristic_length must be > 0 [m]")
        self.clip_tol = float(clip_tol)
        self._init_relaxed(friction, surfaces, fit_tolerance, criterion)

    def _init_relaxed(self, friction, surfaces, fit_tolerance, criterion) -> None:
        from .located import CRITERIA
        from .relaxed import phalanx_surfaces

        if friction is not None and not (np.isfinite(friction) and friction >= 0):
            raise ParameterError(f"friction must be a coefficient >= 0, got {friction}")
        if self.method == "friction_cone" and friction is None:
            raise ParameterError(
                'method="friction_cone" needs the friction coefficient: friction=mu (e.g. 0.5)'
            )
        if criterion not in CRITERIA:
            raise ParameterError(
                f"unknown criterion {criterion!r}; choose one of {', '.join(CRITERIA)}"
            )
        if not (np.isfinite(fit_tolerance) and fit_tolerance >= 0):
            raise ParameterError(f"fit_tolerance must be >= 0, got {fit_tolerance}")
        self.friction = None if friction is None else float(friction)
        self.fit_tolerance = float(fit_tolerance)
        self.criterion = criterion
        self._surface_spec = surfaces
        self._surfaces = None
        if self.method in ("friction_cone", "located") or surfaces is not None:
            self._surfaces = phalanx_surfaces(self.finger, surfaces)

    @property
    def surfaces(self):
        """The palmar contact segment of every phalanx (:class:`~handmodel.PhalanxSurface`),
        used by ``"friction_cone"`` and ``"located"``."""
        if self._surfaces is None:
            from .relaxed import phalanx_surfaces

            self._surfaces = phalanx_surfaces(self.finger, self._surface_spec)
        return self._surfaces

    # ------------------------------------------------------------------ build
    def build(self, q, f, g=None) -> EstimationProblem:
        """Assemble ``A lambda = tau`` for the samples.

        Args:
            q: (n,) or (N, n) independent coordinates [rad].
            f: Tendon force [N], a scalar or (N,).
            g: Gravity in the base frame [m/s^2], (3,) or (N, 3); ``None``: no gravity.

        Raises:
            InputError: Wrong shapes, or NaN/inf in ``q``, ``f`` or ``g``.
        """
        fg = self.finger
        arr, single = as_batch(q, fg.n, "q")
        N = len(arr)
        f_arr = as_samples(f, N, "f")
        E = np.zeros((N, fg.n)) if self.elastic is None else self._elastic(arr)
        # one gravity vector for every sample is folded into the compiled gravity map
        gs = None if g is None else as_batch(g, 3, "g")[0][0] if np.ndim(g) == 1 else g
        if gs is not None and np.ndim(gs) == 2:
            gs = as_vectors(gs, N, "g")
        # A, frames and gravity in one evaluation by the finger's backend (the compiled
        # planar chain: one pass over chunks, without the contact Jacobians)
        contact = fg.contact_problem(arr, gs)
        A, points, dirs, G = contact.A, contact.points, contact.directions, contact.gravity
        if G is None:
            G = np.zeros((N, fg.n))
        tau = self.transmission.torque(f_arr) - E - G
        cond = _linalg.condition(A)
        return EstimationProblem(
            q=arr,
            f=f_arr,
            A=A,
            tau=tau,
            elastic=E,
            gravity=G,
            points=points,
            directions=dirs,
            condition=cond,
            within_limits=np.asarray(fg.within_limits(arr), bool).reshape(N),
            single=single,
        )

    def _elastic(self, q: np.ndarray) -> np.ndarray:
        E = np.asarray(self.elastic.torque(q), dtype=float)
        if E.shape != q.shape:
            raise ParameterError(f"the elastic field returned shape {E.shape} for q {q.shape}")
        if not np.all(np.isfinite(E)):
            bad = int(np.argwhere(~np.isfinite(E))[0, 0])
            raise InputError(f"the elastic field is not finite at sample {bad}", "q")
        return E

    # ------------------------------------------------------------------ solve
    def solve(self, problem: EstimationProblem) -> Estimate:
        """Solve a built problem with this estimator's method."""
        A, tau = problem.A, problem.tau
        _, n, m = A.shape
        square = n == m
        ill = (problem.condition > self.max_condition) | (not square)
        extra: dict[str, np.ndarray] = {}
        if self.method == "paper":
            raw = self._paper(A, tau, square)
            forces = np.maximum(raw, 0.0)
        elif self.method == "nnls":
            forces = _nnls(A, tau)
            raw = forces
        elif self.method in ("friction_cone", "located"):
            forces, extra = self._relaxed(problem)
            raw = forces
        else:
            raw, extra = self._pinv(problem)
            forces = np.maximum(raw, 0.0)
        clipped = raw < -self.clip_tol
        residual = extra.pop("residual", None)
        if residual is None:
            residual = np.einsum("nij,nj->ni", A, forces) - tau
        points = extra.pop("points", problem.points)
        out_of_limits = ~problem.within_limits
        valid = ~ill & ~out_of_limits & np.all(np.isfinite(forces), axis=1)
        result = Estimate(
            method=self.method,
            forces=forces,
            raw=raw,
            tau=tau,
            residual=residual,
            condition=problem.condition,
            ill_conditioned=ill,
            out_of_limits=out_of_limits,
            clipped=clipped,
            valid=valid,
            points=points,
            directions=problem.directions,
            **extra,
        )
        return unbatch(result) if problem.single else result

    def estimate(self, q, f, g=None, *, noise=None) -> Estimate:
        """Build and solve in one call (see :meth:`build` for the arguments).

        Args:
            noise: Optional :class:`~handmodel.estimation.uncertainty.Noise`: also fill
                ``Estimate.covariance`` by linearisation (:mod:`handmodel.estimation.uncertainty`).
        """
        if noise is not None:
            from .uncertainty import estimate_with_covariance

            return estimate_with_covariance(self, q, f, g, noise)
        return self.solve(self.build(q, f, g))

    def _relaxed(self, problem: EstimationProblem) -> tuple[np.ndarray, dict]:
        from .friction import solve_friction_cone
        from .located import solve_located
        from .relaxed import surface_columns

        cols = surface_columns(self.finger, problem.q, self.surfaces, problem.A)
        if self.method == "friction_cone":
            sol = solve_friction_cone(cols, problem.tau, self.friction)
        else:
            sol = solve_located(
                cols,
                problem.tau,
                self.friction or 0.0,
                tolerance=self.fit_tolerance,
                criterion=self.criterion,
                scale=np.linalg.norm(self.transmission.torque(problem.f), axis=-1),
            )
        extra = {
            "tangential": sol.tangential,
            "tangents": sol.tangents,
            "location": sol.location,
            "residual": sol.residual,
            "points": sol.points,
        }
        if self.method == "located":
            extra["levels"] = sol.levels
        return sol.forces, extra

    @staticmethod
    def _paper(A: np.ndarray, tau: np.ndarray, square: bool) -> np.ndarray:
        # in chunks; triangular maps by substitution; exactly singular samples get the
        # minimum-norm solution
        if square:
            return _linalg.solve_square(A, tau)
        return _linalg.pinv_solve(A, tau)

    def _pinv(self, problem: EstimationProblem) -> tuple[np.ndarray, dict]:
        fg = self.finger
        N, n, m = problem.A.shape
        lc = self.characteristic_length
        q = problem.q
        _, rotations, jac = fg.kinematics(q)
        dirs = problem.directions
        axis = fg.flexion_axis
        # phalanx direction u in the base frame
        u_local = np.array([p.direction for p in fg.phalanx_info])
        u = np.einsum("nkij,kj->nki", rotations, u_local)
        _, _, Jp = fg.contact_frames(q)
        Jw = jac[:, :, 3:]  # (N, m, 3, n)
        W = np.empty((N, n, 3 * m))
        W[:, :, 0::3] = np.einsum("nkc,nkci->nik", u, Jp)
        W[:, :, 1::3] = np.einsum("nkc,nkci->nik", dirs, Jp)
        W[:, :, 2::3] = lc * np.einsum("c,nkci->nik", axis, Jw)
        x = np.einsum("nij,nj->ni", np.linalg.pinv(W), problem.tau)
        wrenches = x.reshape(N, m, 3).copy()
        wrenches[..., 2] *= lc
        Fu, Fn, M = wrenches[..., 0], wrenches[..., 1], wrenches[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            offset = np.where(np.abs(Fn) > 1e-15, M / Fn, np.inf)
        start = np.array([p.start for p in fg.phalanx_info])
        cpt = np.array([c.point for c in fg.contacts])
        along = np.einsum("kc,kc->k", cpt - start, u_local)
        length = np.array([p.length for p in fg.phalanx_info])
        pos = along + offset
        magnitude = np.hypot(Fu, Fn)
        off = ((pos < 0) | (pos > length) | ~np.isfinite(pos)) & (magnitude > 1e-12)
        return Fn, {"wrenches": wrenches, "line_offset": offset, "off_phalanx": off}


def _nnls(A: np.ndarray, tau: np.ndarray) -> np.ndarray:
    from scipy.optimize import nnls

    out = np.empty((A.shape[0], A.shape[2]))
    for s in range(A.shape[0]):
        out[s], _ = nnls(A[s], tau[s])
    return out
