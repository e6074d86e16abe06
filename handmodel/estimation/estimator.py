"""Contact force estimation from posture and tendon force (paper eq. 6 and 17-19).

A finger at posture ``q`` under tendon force ``f`` is in quasi-static balance::

    J_r^T(q) lambda = tau,      tau = r f - E(q) - G(q)                     (eq. 14)

with ``J_r^T`` the contact map of :meth:`Finger.reduced_jacobian` and ``lambda`` the
normal force each phalanx exerts on the object [N]. The estimator computes ``tau`` from
the model and recovers ``lambda`` with one of the registered methods
(:mod:`handmodel.estimation.methods`, which lists them with their options;
:func:`~handmodel.estimation.methods.method_names`): the paper's eq. (19) by default.

Build and solve are separate: :meth:`ContactEstimator.build` returns the
:class:`EstimationProblem` (matrices, torques, conditioning) for inspection, and
:meth:`ContactEstimator.solve` returns an :class:`Estimate` that reports its residual and
per-sample validity.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _linalg
from .._validation import as_batch, as_real, as_tendon_force, as_vectors, unbatch
from ..exceptions import FingerError, InputError, ParameterError
from ..model.finger import Finger
from ..terms.elastic import ElasticField, field_size
from ..terms.transmission import Transmission, checked_transmission
from . import stops
from ._finite import finite_rows, solve_finite
from .methods import get_method, method_names, resolve_options
from .problem import Estimate, EstimationProblem

if TYPE_CHECKING:
    from .fused import FusedPaper

#: Names of the registered estimation methods (:data:`handmodel.estimation.methods.METHODS`).
METHODS = method_names()


class ContactEstimator:
    """Estimate the normal contact force on each phalanx of a finger.

    Args:
        finger: The finger model.
        elastic: Its elastic field ``E(q)`` (e.g. :class:`~handmodel.SoftHandLigament`);
            ``None`` for no springs.
        transmission: Tendon moment arms ``r`` (n,) [m], or a
            :class:`~handmodel.Transmission`.
        method: A registered method (:mod:`handmodel.estimation.methods` lists them
            and their options): ``"paper"`` (eq. 19) by default.
        max_condition: Contact maps with a larger condition number are flagged.
        clip_tol: Components of ``raw`` above ``-clip_tol`` [N] are not reported as
            clipped (round-off).
        limit_tol: A coordinate within this of one of its limits [rad] is at a joint
            stop (``Estimate.at_limit``); its stop reaction becomes an unknown (see
            :class:`Estimate`). Raise it to the posture's noise for measured data.
        surfaces: ``{link: PhalanxSurface | (start, end)}`` overriding the palmar
            segments read from the collision geometry
            (:func:`handmodel.estimation.relaxed.phalanx_surfaces`), used by the methods
            that locate contacts (:attr:`Method.surfaces`).
        kernel: How :meth:`estimate` runs the ``"paper"`` method
            (:mod:`handmodel.estimation.fused`): ``"auto"`` (default) the compiled
            numba kernel where it applies and numba is installed, else NumPy;
            ``"numpy"`` always NumPy; ``"numba"`` the kernel or an error. The results
            agree to round-off.
        **options: The method's options by name (each method's
            :attr:`~handmodel.estimation.methods.Method.options`, with defaults and
            units), e.g. ``friction=mu`` for ``"friction_cone"``. Options of the other
            methods are validated and unused.

    Attributes:
        method: The method's name.
        kernel: ``"numba"`` or ``"numpy"``: what :meth:`estimate` runs.
        kernel_reason: Why not the compiled kernel (empty when it runs).

    Raises:
        ParameterError: Unknown method, option or kernel (the message names the valid
            ones), a missing or invalid option, parameters whose size does not match
            the finger's coordinates, or ``kernel="numba"`` where it cannot run.
        OptionalDependencyError: ``kernel="numba"`` without numba installed.
    """

    def __init__(
        self,
        finger: Finger,
        elastic: ElasticField | None = None,
        transmission=None,
        method: str = "paper",
        *,
        max_condition: float = 1e6,
        clip_tol: float = 1e-9,
        limit_tol: float = 1e-6,
        surfaces=None,
        kernel: str = "auto",
        **options: Any,
    ) -> None:
        entry = get_method(method)
        self.finger = finger
        self.transmission = _transmission(finger, transmission)
        _check_elastic(finger, elastic)
        if not (max_condition > 1):
            raise ParameterError(f"max_condition must be > 1, got {max_condition}")
        if not (np.isfinite(clip_tol) and clip_tol >= 0):
            raise ParameterError(
                f"clip_tol must be a finite tolerance >= 0 [N], got {clip_tol}; a component "
                "of raw below -clip_tol is reported as clipped"
            )
        self.elastic = elastic
        self.method = method
        self.max_condition = float(max_condition)
        self.clip_tol = float(clip_tol)
        self.limit_tol = float(limit_tol)
        stops.at_limit(np.zeros((0, finger.n)), finger.lower, finger.upper, self.limit_tol)
        self._options = resolve_options(entry, options)
        self._method = entry
        self._surface_spec = surfaces
        self._surfaces = None
        if entry.surfaces or surfaces is not None:
            _ = self.surfaces  # read now, so that bad geometry fails here
        from .fused import choose_kernel

        self.kernel, self.kernel_reason = choose_kernel(self, kernel)
        self._fused: FusedPaper | None = None
        compiled = "solver" in entry.option_names and self._options["solver"] != "reference"
        if self.kernel == "numba" or compiled:  # one notice before a first compilation
            from .._compile_notice import install

            install(import_numba=True)

    @property
    def options(self) -> Mapping[str, Any]:
        """Every method option by name, validated (read-only): the given values, else
        this method's defaults (:attr:`~handmodel.estimation.methods.Method.options`)."""
        return MappingProxyType(self._options)

    @property
    def surfaces(self):
        """The palmar contact segment of every phalanx (:class:`~handmodel.PhalanxSurface`),
        used by the methods that locate contacts
        (:attr:`~handmodel.estimation.methods.Method.surfaces`)."""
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
        arr, single, f_arr, gs = self._inputs(q, f, g)
        N = len(arr)
        E = self._elastic(arr)
        # A, frames and gravity in one evaluation by the finger's backend (the compiled
        # planar chain: one pass over chunks, without the contact Jacobians)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is flagged per sample
            contact = fg.contact_problem(arr, gs)
        A, points, dirs, G = contact.A, contact.points, contact.directions, contact.gravity
        if points is None or dirs is None:  # asked for with frames=True (the default)
            raise FingerError(f"finger {fg.name!r}: its backend returned no contact frames")
        if G is None:
            G = np.zeros((N, fg.n))
        with np.errstate(over="ignore", invalid="ignore"):
            tau = self.transmission.torque(f_arr) - E - G
        finite = np.all(np.isfinite(A), axis=(1, 2))
        cond = np.full(N, np.inf)
        cond[finite] = _linalg.condition(A[finite])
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

    def _inputs(self, q, f, g) -> tuple[np.ndarray, bool, np.ndarray, np.ndarray | None]:
        """Validated ``q`` (N, n), whether it was one sample, ``f`` (N,) and gravity:
        ``None``, one (3,) vector (folded into the compiled gravity map) or (N, 3)."""
        arr, single = as_batch(q, self.finger.n, "q")
        N = len(arr)
        return arr, single, as_tendon_force(f, N), gravity_input(g, N)

    def _elastic(self, q: np.ndarray) -> np.ndarray:
        """``E(q)`` (N, n) [N m] for ``q`` (N, n), zeros without a field."""
        if self.elastic is None:
            return np.zeros(q.shape)
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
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
        ill = (problem.condition > self.max_condition) | (n != m)
        finite = finite_rows(problem)
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite results are flagged
            if problem.size and np.all(finite):
                sol = self._method.solve(problem, self)
            else:  # overflowing samples are flagged, not solved; an empty batch has shapes
                sol = solve_finite(problem, self, finite)
        forces = sol.forces
        residual = sol.residual
        with np.errstate(over="ignore", invalid="ignore"):
            if residual is None:
                residual = np.einsum("nij,nj->ni", A, forces) - tau
            # torques whose squared norm overflows (above about 1e154 N m) mean no model
            sound = finite & np.isfinite(np.sum(tau * tau, axis=1))
            sound &= np.isfinite(_linalg.norms(residual))
        sound &= np.all(np.isfinite(forces), axis=1) & np.all(np.isfinite(sol.raw), axis=1)
        out_of_limits = ~problem.within_limits
        at = stops.at_limit(problem.q, self.finger.lower, self.finger.upper, self.limit_tol)
        raw = sol.raw
        reaction = np.zeros_like(tau)
        span = np.stack([forces, forces], axis=-1)
        determined = np.ones(forces.shape, bool)
        stopped = np.any(at != 0, axis=1)
        # re-solved with the stop reactions: samples on a stop, not those beyond it by
        # more than limit_tol (out of limits: invalid anyway) nor overflowing ones
        solvable = (
            stopped
            & sound
            & ~stops.beyond(problem.q, self.finger.lower, self.finger.upper, self.limit_tol)
        )
        determined[stopped & ~solvable] = False
        rows = np.flatnonzero(solvable)
        if len(rows) and self._method.stops:
            st = stops.solve_at_stops(A[rows], tau[rows], at[rows])
            forces, raw, residual = forces.copy(), raw.copy(), residual.copy()
            forces[rows] = raw[rows] = st.forces
            residual[rows] = st.residual
            reaction[rows] = st.reaction
            span[rows] = np.stack([st.lower, st.upper], axis=-1)
            determined[rows] = st.determined
        elif len(rows):
            determined[rows] = False
        if n < m:  # fewer torques than forces: what they leave free, off the stops
            free = np.flatnonzero(sound & ~stopped)
            if len(free):
                st = stops.solve_at_stops(A[free], tau[free], at[free])
                span[free] = np.stack([st.lower, st.upper], axis=-1)
                determined[free] = st.determined
        result = Estimate(
            method=self.method,
            forces=forces,
            raw=raw,
            tau=tau,
            residual=residual,
            condition=problem.condition,
            ill_conditioned=ill,
            out_of_limits=out_of_limits,
            clipped=raw < -self.clip_tol,
            valid=~ill
            & ~out_of_limits
            & sound
            & np.all(np.isfinite(forces), axis=1)
            & np.all(determined, axis=1),
            points=problem.points if sol.points is None else sol.points,
            directions=problem.directions,
            details=sol.details,
            at_limit=at,
            determined=determined,
            reaction=reaction,
            force_range=span,
            underdetermined=np.full(len(forces), n < m),
        )
        return _unbatch(result) if problem.single else result

    def estimate(self, q, f, g=None, *, noise=None) -> Estimate:
        """Build and solve in one call (see :meth:`build` for the arguments).

        Args:
            noise: Optional :class:`~handmodel.estimation.uncertainty.Noise`: also fill
                ``Estimate.covariance`` by linearisation (:mod:`handmodel.estimation.uncertainty`).
        """
        if noise is not None:
            from .uncertainty import estimate_with_covariance

            return estimate_with_covariance(self, q, f, g, noise)
        if self.kernel == "numba":
            arr, single, f_arr, gs = self._inputs(q, f, g)
            if self._fused is None or not self._fused.matches(self):
                from .fused import FusedPaper

                self._fused = FusedPaper(self)
            if self._fused.supports(gs):
                result = self._fused.estimate(self, arr, f_arr, gs)
                return _unbatch(result) if single else result
        if self._method.surfaces:  # friction_cone, located: their problem built compiled
            from .relaxed_fused import fused_relaxed

            prepared = fused_relaxed(self)
            if prepared is not None:
                arr, single, f_arr, gs = self._inputs(q, f, g)
                problem = prepared.problem(self, arr, f_arr, gs, single)
                if problem is not None:
                    return self.solve(problem)
        return self.solve(self.build(q, f, g))


def gravity_input(g, N: int) -> np.ndarray | None:
    """Validated gravity [m/s^2] for N samples: ``None``, one (3,) vector (folded into
    the compiled gravity map) or (N, 3).

    Raises:
        InputError: Not real numbers of those shapes, or not finite.
    """
    if g is None:
        return None
    g_arr = as_real(g, "g")
    return as_batch(g_arr, 3, "g")[0][0] if g_arr.ndim == 1 else as_vectors(g_arr, N, "g")


def _transmission(finger: Finger, transmission) -> Transmission:
    """The moment arms as a :class:`Transmission` with one arm per coordinate."""
    if transmission is None:
        raise ParameterError(
            "give the tendon moment arms: transmission=r with r of shape "
            f"({finger.n},) [m], one per coordinate {list(finger.coordinate_names)}"
        )
    return checked_transmission(transmission, finger.n, "finger", finger.coordinate_names)


def _check_elastic(finger: Finger, elastic: ElasticField | None) -> None:
    """The elastic field, if any, is defined for one or all of the finger's coordinates."""
    if elastic is None:
        return
    size = field_size(elastic)
    if size not in (1, finger.n):
        raise ParameterError(
            f"the elastic field is defined for {size} coordinates but the finger has "
            f"{finger.n} {list(finger.coordinate_names)}"
        )


def _unbatch(result: Estimate) -> Estimate:
    """One sample's estimate: the sample axis dropped, in the details too."""
    result = unbatch(result)
    if dataclasses.is_dataclass(result.details):
        result = dataclasses.replace(result, details=unbatch(result.details))
    return result
