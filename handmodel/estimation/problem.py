"""What an estimator builds and returns: :class:`EstimationProblem` and :class:`Estimate`.

An :class:`Estimate` holds what every method computes; what only one method computes is
in ``Estimate.details``: :class:`PinvDetails`, :class:`RelaxedDetails` or
:class:`ResultantDetails`.

Arrays carry a leading sample axis ``N``; frames are the finger's base frame; forces
are those the phalanges exert on the object [N], torques generalised forces on the
independent coordinates [N m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .shared import SharedDetails
    from .uncertainty import ForceUncertainty

#: :attr:`Estimate.consistent`: the forces leave at most this fraction of the torques
#: ``|tau|`` unexplained.
CONSISTENCY_TOL = 0.1
#: :attr:`Estimate.consistent`: torques below this [N m] count as this much (a residual
#: of a micro-newton-metre is round-off, whatever the torque).
CONSISTENCY_FLOOR = 1e-6


@dataclass(frozen=True)
class EstimationProblem:
    """The linear problem ``A lambda = tau`` for N samples, before solving.

    Attributes:
        q: (N, n) coordinates [rad].
        f: (N,) tendon force [N].
        A: (N, n, m) contact map ``J_r^T`` [m].
        tau: (N, n) generalised force the contacts must explain, ``r f - E - G`` [N m].
        elastic: (N, n) spring term ``E(q)`` [N m].
        gravity: (N, n) gravity term ``G(q)`` [N m] (zeros without gravity).
        points: (N, m, 3) contact points in the base frame [m].
        directions: (N, m, 3) contact directions in the base frame.
        condition: (N,) condition number of ``A`` (ratio of extreme singular values).
        within_limits: (N,) whether every joint is inside its URDF limits.
        single: The input was one sample; results are returned unbatched.
    """

    q: np.ndarray
    f: np.ndarray
    A: np.ndarray
    tau: np.ndarray
    elastic: np.ndarray
    gravity: np.ndarray
    points: np.ndarray
    directions: np.ndarray
    condition: np.ndarray
    within_limits: np.ndarray
    single: bool = False

    @property
    def size(self) -> int:
        """Number of samples N."""
        return len(self.q)


@dataclass(frozen=True)
class PinvDetails:
    """What the naive ``"pinv"`` baseline (eq. 6) computes besides the normal forces.

    Attributes:
        wrenches: (N, m, 3) per phalanx: force along the phalanx, force along the
            normal [N], moment about the flexion axis [N m], at the contact point.
        line_offset: (N, m) signed distance along the phalanx from the contact point to
            where the wrench's line of action crosses the phalanx axis [m] (``inf``
            when the force is parallel to it).
        off_phalanx: (N, m) that crossing lies outside the phalanx.
    """

    wrenches: np.ndarray
    line_offset: np.ndarray
    off_phalanx: np.ndarray


@dataclass(frozen=True)
class RelaxedDetails:
    """What the estimators relaxing H1*/H2* (``"friction_cone"``, ``"located"``) add.

    Attributes:
        tangential: (N, m) tangential force of each phalanx on the object along
            ``tangents`` [N], within ``|tangential| <= mu forces``.
        tangents: (N, m, 3) unit tangents of the palmar surfaces in the base frame.
        location: (N, m) contact position ``u`` in [0, 1] along each phalanx's palmar
            segment (NaN without force); the estimate's ``points`` are on that surface.
        levels: (N, m) for ``"located"``: the chosen relaxation of each phalanx
            (``"fixed"``, ``"located"``, ``"friction"``, ``"free"``; ``""``: no contact);
            ``None`` for ``"friction_cone"`` (every phalanx ``"friction"``).
    """

    tangential: np.ndarray
    tangents: np.ndarray
    location: np.ndarray
    levels: np.ndarray | None = None

    @property
    def tangential_vectors(self) -> np.ndarray:
        """(N, m, 3) tangential force of each phalanx on the object, base frame [N]."""
        return self.tangential[..., None] * self.tangents


@dataclass(frozen=True)
class ResultantDetails:
    """What the ``"resultant"`` method computes: one normal force per finger.

    The force acts on phalanx ``phalanx`` along ``direction``, its line of action
    through ``point``. With two or more coordinates the torques determine both
    (``located``); with one coordinate only the generalised force is determined and the
    resultant is stated at the contact point of a chosen phalanx
    (:mod:`handmodel.estimation.methods.resultant`).

    Attributes:
        phalanx: (N,) index of the phalanx the resultant acts on.
        magnitude: (N,) its magnitude along ``direction`` [N], >= 0.
        point: (N, 3) its point of application, on the line through the phalanx's
            contact point along the phalanx, base frame [m].
        direction: (N, 3) unit direction of the force on the object, base frame.
        position: (N,) distance of ``point`` along the phalanx from its proximal end
            (its link frame origin) [m].
        located: (N,) the torques determine the magnitude and the line of action: a
            single normal force on exactly one phalanx, within its span, explains them
            within the method's ``fit_tolerance``. Always ``False`` with one coordinate
            (the line of action is then the stated one).
        explained: (N,) the resultant explains the torques within ``fit_tolerance``
            with a non-negative magnitude (a pushing contact).
        residual_norm: (N,) norm of what the resultant leaves unexplained [N m].
    """

    phalanx: np.ndarray
    magnitude: np.ndarray
    point: np.ndarray
    direction: np.ndarray
    position: np.ndarray
    located: np.ndarray
    explained: np.ndarray
    residual_norm: np.ndarray

    @property
    def vector(self) -> np.ndarray:
        """(N, 3) the resultant force on the object, base frame [N]."""
        return self.magnitude[..., None] * self.direction


@dataclass(frozen=True)
class Estimate:
    """Estimated contact forces and how far to trust them.

    Arrays have a leading sample axis N, dropped when a single sample was given.

    Attributes:
        method: The method that produced it.
        forces: (N, m) normal force of each phalanx on the object [N], >= 0.
        raw: (N, m) the solution before clipping (``"paper"``), or the normal
            components of the naive wrenches (``"pinv"``) [N]; may be negative.
        tau: (N, n) generalised force to explain, ``r f - E - G`` [N m].
        residual: (N, n) ``A forces - tau`` [N m]: what the forces leave unexplained.
        condition: (N,) condition number of the contact map.
        ill_conditioned: (N,) condition above the estimator's ``max_condition``, or a
            non-square contact map (more or fewer phalanges than coordinates).
        out_of_limits: (N,) a joint is outside its URDF limits.
        clipped: (N, m) a component of ``raw`` was negative and set to zero.
        valid: (N,) the method could solve the sample as its model states it: well
            conditioned (so never on an ``underdetermined`` finger: its per-phalanx
            forces are not determined), within limits, finite (forces, ``raw``, the
            residual's norm, and ``tau`` with a representable squared norm, below about
            1e154 N m) and, at a joint stop, every force determined (see below). A
            sample whose contact map overflows (``q = 1e308`` rad) is not solved: its
            forces are NaN. A sample whose torques overflow that bound (a tendon force
            of ``1e300`` N) is solved but not valid. ``valid`` does not look at the
            residual: a ``"paper"`` estimate that clips a negative force is valid
            even when the clipped forces leave most of ``tau`` unexplained (the
            hypotheses do not hold there); :attr:`consistent` says whether the forces
            explain the torques, and a sample to trust is ``valid & consistent``.
        points: (N, m, 3) contact points in the base frame [m].
        directions: (N, m, 3) contact directions in the base frame.
        details: What only this estimate's method computes, of that method's
            :attr:`~handmodel.estimation.methods.Method.details` type (e.g.
            :class:`PinvDetails`, :class:`RelaxedDetails`); ``None`` for a method
            without details.
        covariance: (N, m, m) covariance of ``forces`` [N^2] by linearisation, when
            requested (:mod:`handmodel.estimation.uncertainty`); ``None`` otherwise.
        at_limit: (N, n) int8 per coordinate: ``-1`` within the estimator's
            ``limit_tol`` [rad] of (or below) its lower limit, ``+1`` of its upper limit,
            ``0`` free.
        determined: (N, m) whether the torques fix each phalanx's force.
        reaction: (N, n) joint-stop reaction ``rho`` [N m] of the solution (``>= 0`` at
            a lower stop, ``<= 0`` at an upper one, 0 off the stops).
        force_range: (N, m, 2) least and greatest force of each phalanx over the
            solutions that explain the torques as well [N] (both ``forces`` off the
            stops, where the torques fix every force). On an ``underdetermined`` finger
            (fewer coordinates than phalanges) the ``n`` torques leave forces free
            whatever the method: there ``force_range`` bounds each phalanx's normal
            force at its contact point over every non-negative solution of
            ``A forces = tau`` (two linear programmes per phalanx and sample, as at a
            stop), and ``determined`` marks the forces every one of them shares; the
            method's ``forces`` are one choice among them (``"resultant"``: all on one
            phalanx).

    Joint stops: a coordinate at a stop carries an unknown stop reaction, so the
    balance becomes ``A forces - reaction = tau`` and may no longer fix every force.
    For the methods whose model is the normal forces at the paper's points
    (``"paper"``, ``"nnls"``) such a sample is re-solved with the reactions as extra
    non-negative unknowns (:mod:`handmodel.estimation.stops`): ``forces`` is one
    non-negative solution, ``force_range`` bounds each force over all of them,
    ``determined`` marks those it fixes (``residual`` includes the reaction), and the
    sample is ``valid`` only if every force is determined. For the other methods a
    sample at a stop has ``determined`` all False and is never valid. Off the stops
    ``determined`` is all True and ``reaction`` zero.
        underdetermined: (N,) fewer coordinates than phalanges (a coupled finger): the
            ``n`` torques cannot determine ``m`` per-phalanx forces, whatever the
            method; the ``"resultant"`` method reports what they determine.
        uncertainty: The spread of ``forces`` under input noise, through the clipping
            at zero (a :class:`~handmodel.estimation.uncertainty.ForceUncertainty`:
            mean, std, bias), when requested; ``None`` otherwise.
    """

    method: str
    forces: np.ndarray
    raw: np.ndarray
    tau: np.ndarray
    residual: np.ndarray
    condition: np.ndarray
    ill_conditioned: np.ndarray
    out_of_limits: np.ndarray
    clipped: np.ndarray
    valid: np.ndarray
    points: np.ndarray
    directions: np.ndarray
    details: PinvDetails | RelaxedDetails | ResultantDetails | SharedDetails | None = None
    covariance: np.ndarray | None = None
    at_limit: np.ndarray | None = None
    determined: np.ndarray | None = None
    reaction: np.ndarray | None = None
    force_range: np.ndarray | None = None
    underdetermined: np.ndarray | bool = False
    uncertainty: ForceUncertainty | None = None

    @property
    def residual_norm(self) -> np.ndarray:
        """Euclidean norm of the residual per sample [N m] (``inf`` where it overflows)."""
        from .._linalg import norms

        return norms(self.residual)

    @property
    def vectors(self) -> np.ndarray:
        """(N, m, 3) force of each phalanx on the object, in the base frame [N]."""
        out = self.forces[..., None] * self.directions
        if isinstance(self.details, RelaxedDetails):
            out = out + self.details.tangential_vectors
        return out

    @property
    def std(self) -> np.ndarray | None:
        """(N, m) standard deviation of ``forces`` [N], if a covariance was computed:
        ``uncertainty.std`` (through the clipping at zero, or sampled) when set, else
        the square root of the covariance's diagonal."""
        if self.uncertainty is not None:
            return self.uncertainty.std
        if self.covariance is None:
            return None
        return np.sqrt(np.maximum(np.diagonal(self.covariance, axis1=-2, axis2=-1), 0.0))

    @property
    def in_contact(self) -> np.ndarray:
        """(N, m) phalanges with a positive estimated force."""
        return self.forces > 0

    @property
    def consistent(self) -> np.ndarray:
        """(N,) the forces explain the torques: ``|residual| <= CONSISTENCY_TOL
        max(|tau|, CONSISTENCY_FLOOR)``, at most 10 % of ``tau`` left unexplained
        (:data:`CONSISTENCY_TOL`, :data:`CONSISTENCY_FLOOR` = 1e-6 N m).

        Beside :attr:`valid`, which says the method could solve the sample: a sample
        whose hypotheses do not hold (``"paper"`` clipping a negative force the torques
        ask for) can be valid and not consistent. ``False`` where the residual is not
        finite. :meth:`is_consistent` takes other tolerances.
        """
        return self.is_consistent(CONSISTENCY_TOL, CONSISTENCY_FLOOR)

    def is_consistent(self, tol: float = 1e-9, floor: float = 1.0) -> np.ndarray:
        """Samples whose forces explain ``tau``: ``|residual| <= tol max(|tau|, floor)``.

        Args:
            tol: Fraction of the torques' norm the residual may reach [-].
            floor: Torque norm [N m] below which the bound is ``tol floor``.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            scale = np.maximum(np.linalg.norm(self.tau, axis=-1), floor)
            return self.residual_norm <= tol * scale
