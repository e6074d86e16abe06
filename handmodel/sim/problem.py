"""The quasi-static problem and its solution: the cases to solve and their equilibria.

:class:`EquilibriumProblem` is what :meth:`QuasiStaticSolver.build
<handmodel.sim.QuasiStaticSolver.build>` assembles; :class:`Equilibrium` is what
:meth:`~handmodel.sim.QuasiStaticSolver.solve` returns: postures, the net generalised
force on the finger [N m], the joint-stop reactions, and :meth:`Equilibrium.check` to
verify them from the stored arrays alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .loads import Loads

__all__ = ["Equilibrium", "EquilibriumProblem"]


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
    lower: np.ndarray | None = field(repr=False, default=None)
    upper: np.ndarray | None = field(repr=False, default=None)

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

    def check(self, tol: float | None = None) -> bool | np.ndarray:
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
        if self.lower is not None and self.upper is not None:
            ok &= np.all((q >= self.lower - 1e-12) & (q <= self.upper + 1e-12), axis=-1)
        return bool(ok[0]) if np.ndim(self.q) == 1 else ok
