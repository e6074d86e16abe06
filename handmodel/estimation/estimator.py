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
from typing import Any

import numpy as np

from .. import _linalg
from .._validation import as_batch, as_samples, as_vectors, unbatch
from ..exceptions import InputError, ParameterError
from ..model.finger import Finger
from ..terms.elastic import ElasticField, field_size
from ..terms.transmission import Transmission
from .methods import get_method, method_names, resolve_options
from .problem import Estimate, EstimationProblem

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
        self.elastic = elastic
        self.method = method
        self.max_condition = float(max_condition)
        self.clip_tol = float(clip_tol)
        self._options = resolve_options(entry, options)
        self._method = entry
        self._surface_spec = surfaces
        self._surfaces = None
        if entry.surfaces or surfaces is not None:
            _ = self.surfaces  # read now, so that bad geometry fails here
        from .fused import choose_kernel

        self.kernel, self.kernel_reason = choose_kernel(self, kernel)
        self._fused = None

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
        E = np.zeros((N, fg.n)) if self.elastic is None else self._elastic(arr)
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

    def _inputs(self, q, f, g) -> tuple[np.ndarray, bool, np.ndarray, np.ndarray | None]:
        """Validated ``q`` (N, n), whether it was one sample, ``f`` (N,) and gravity:
        ``None``, one (3,) vector (folded into the compiled gravity map) or (N, 3)."""
        arr, single = as_batch(q, self.finger.n, "q")
        N = len(arr)
        f_arr = as_samples(f, N, "f")
        gs = None if g is None else as_batch(g, 3, "g")[0][0] if np.ndim(g) == 1 else g
        if gs is not None and np.ndim(gs) == 2:
            gs = as_vectors(gs, N, "g")
        return arr, single, f_arr, gs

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
        ill = (problem.condition > self.max_condition) | (n != m)
        sol = self._method.solve(problem, self)
        forces = sol.forces
        residual = sol.residual
        if residual is None:
            residual = np.einsum("nij,nj->ni", A, forces) - tau
        out_of_limits = ~problem.within_limits
        result = Estimate(
            method=self.method,
            forces=forces,
            raw=sol.raw,
            tau=tau,
            residual=residual,
            condition=problem.condition,
            ill_conditioned=ill,
            out_of_limits=out_of_limits,
            clipped=sol.raw < -self.clip_tol,
            valid=~ill & ~out_of_limits & np.all(np.isfinite(forces), axis=1),
            points=problem.points if sol.points is None else sol.points,
            directions=problem.directions,
            details=sol.details,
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
        return self.solve(self.build(q, f, g))


def _transmission(finger: Finger, transmission) -> Transmission:
    """The moment arms as a :class:`Transmission` with one arm per coordinate."""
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
    return tr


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
