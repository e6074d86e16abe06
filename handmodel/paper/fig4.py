"""Fig. 4: how the paper's estimate degrades when the force leans (gamma) or carries a moment M.

The finger settles under a known inclined force with a moment at each phalanx (the
quasi-static solver), and the paper's estimator, which assumes H1* and H2*, is scored
against it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import progress as progress_bar
from .._optional import pyplot, save_figure
from ..designs import softhand
from ..estimation.estimator import ContactEstimator
from ..exceptions import ParameterError
from ..model.finger import Finger
from ..sim.quasistatic import Loads, QuasiStaticSolver
from ..terms.elastic import SoftHandLigament
from ._common import PHALANX_NAMES, write_outputs
from ._error_measures import error_index

#: Where the moment ``M`` of Sec. V acts (``Fig4Setup.moment_on``).
MOMENT_READINGS = {
    "phalanx": "a pure moment M on the loaded phalanx",
    "distal": "a pure moment M on the distal phalanx, whichever phalanx carries the force",
    "joint": "a torque M at the loaded phalanx's joint: M on the phalanx, -M on the link "
    "before it (the base for the proximal phalanx)",
}
#: How the inclination ``gamma`` enters the force (``Fig4Setup.gamma_form``).
GAMMA_READINGS = {
    "tangent": "f = F [1, sin(gamma)] (normal, tangential), as printed: |f| = F sqrt(1 + sin^2)",
    "angle": "f = F [cos(gamma), sin(gamma)]: gamma the angle to the normal, |f| = F",
}

#: The paper's statements about Fig. 4 (Sec. V), for side-by-side reporting.
PAPER_FIG4: dict[str, Any] = {
    "error_at_gamma_0": 0.0,
    "worst_case_bound_for_abs_gamma_le_0.3": 0.5,
    "largest_mean_error": {"proximal": 0.6, "medial": 0.8, "distal": 1.0},
}


@dataclass(frozen=True)
class Fig4Setup:
    """Our reading of the Sec. V parameters, SI units.

    The paper lists ``f in [25, 75] Nmm``, ``R_e = [10 10 10] mm``, ``R = [1 1 1] mm``,
    ``P = 0``, ``k = 0.5 Nmm/rad``, ``F in [0.25, 0.75] N``, ``M in [-2, 2] Nmm``,
    ``gamma in [-pi/4, pi/4]``. Read here as:

    * ``R_e`` is the ligaments' envelope radius (eq. 24-25): 0.010 m;
    * ``R`` is the transmission (eq. 1), the tendon's moment arm on each joint's
      generalised coordinate: 0.001 m; so the tendon force is ``f in [25, 75] N`` and
      its generalised force ``R^T f`` spans the printed [25, 75] N mm;
    * ``k = 0.5`` N/mm (eq. 25 makes ``k`` a linear stiffness): 500 N/m;
    * not given, taken from the bundled SoftHand finger: phalanx ``L = 9 mm``, virtual
      link ``D = 13 mm``, each half joint in [0, pi/4], ligament angle ``beta = 30 deg``,
      ``ks = 80``; no gravity (eq. 20 has none);
    * the force acts at the phalanx midpoint; ``M`` is a pure moment on the same phalanx
      (``moment_on``, see :data:`MOMENT_READINGS`), and ``gamma`` enters as
      ``F [1, sin(gamma)]`` (``gamma_form``, see :data:`GAMMA_READINGS`).

    Attributes:
        gammas: Force inclinations [rad] (default: 31 steps over [-pi/4, pi/4] plus
            +-0.3, where the paper states its worst case).
        forces: Force magnitudes ``F`` [N].
        tendon: Tendon forces ``f`` [N].
        moments: Moments ``M`` [N m] (0 must be among them).
        L, D: Phalanx and virtual link lengths [m].
        k: Ligament stiffness [N/m]; P: pre-stretch [-]; R_envelope: [m]; beta: [rad];
        ks: [1/rad]; r: tendon moment arm per coordinate [m].
        moment_on: Where ``M`` acts, a key of :data:`MOMENT_READINGS`.
        gamma_form: How ``gamma`` enters, a key of :data:`GAMMA_READINGS`.
    """

    gammas: tuple[float, ...] = tuple(
        np.union1d(np.linspace(-math.pi / 4, math.pi / 4, 31), [-0.3, 0.3])
    )
    forces: tuple[float, ...] = (0.25, 0.375, 0.5, 0.625, 0.75)
    tendon: tuple[float, ...] = (25.0, 37.5, 50.0, 62.5, 75.0)
    moments: tuple[float, ...] = (-2e-3, -1e-3, 0.0, 1e-3, 2e-3)
    L: float = softhand.DEFAULTS.L
    D: float = softhand.DEFAULTS.D
    k: float = 500.0
    P: float = 0.0
    R_envelope: float = 0.010
    beta: float = math.radians(30.0)
    ks: float = 80.0
    r: float = 0.001
    moment_on: str = "phalanx"
    gamma_form: str = "tangent"

    def __post_init__(self) -> None:
        if self.moment_on not in MOMENT_READINGS:
            raise ParameterError(
                f"moment_on must be one of {sorted(MOMENT_READINGS)}, got {self.moment_on!r}"
            )
        if self.gamma_form not in GAMMA_READINGS:
            raise ParameterError(
                f"gamma_form must be one of {sorted(GAMMA_READINGS)}, got {self.gamma_form!r}"
            )
        for name in ("L", "D", "k", "R_envelope", "r"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name} must be > 0 (SI units), got {getattr(self, name)}")
        for name in ("gammas", "forces", "tendon", "moments"):
            v = np.asarray(getattr(self, name), float)
            if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
                raise ParameterError(f"{name} must be a non-empty list of finite numbers")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if 0.0 not in self.moments:
            raise ParameterError("moments must include 0 (the band of Fig. 4 is M = 0)")
        if min(self.forces) <= 0 or min(self.tendon) <= 0:
            raise ParameterError("forces and tendon forces must be > 0 [N]")

    @classmethod
    def quick(cls) -> Fig4Setup:
        """A small grid for smoke runs and tests."""
        return cls(
            gammas=(-math.pi / 4, -0.3, 0.0, 0.3, math.pi / 4),
            forces=(0.25, 0.75),
            tendon=(25.0, 75.0),
            moments=(-2e-3, 0.0, 2e-3),
        )

    def finger(self) -> Finger:
        """The 3-phalanx SoftHand finger with these lengths."""
        return softhand.finger(3, L=self.L, D=self.D)

    def ligament(self) -> SoftHandLigament:
        """The elastic field with these parameters."""
        return SoftHandLigament(
            k=[self.k] * 3, P=[self.P] * 3, R=[self.R_envelope] * 3, beta=self.beta, ks=self.ks
        )

    def reading(self) -> dict:
        """The reading of the ambiguous parameters, as text and SI numbers."""
        d = asdict(self)
        d.update(
            {
                "R_e": "ligament envelope radius R_envelope = 0.010 m",
                "R": "tendon moment arm r = 0.001 m per coordinate (half angle); "
                "f in [25, 75] N so that R^T f spans the printed [25, 75] N mm",
                "k": "0.5 N/mm = 500 N/m (linear ligament stiffness, eq. 25)",
                "not_in_paper": "L, D, joint limits, beta, ks from the bundled SoftHand finger; "
                "no gravity",
                "force": "phalanx j pushes on the object at its midpoint (n palmar normal, u "
                "along the phalanx toward the tip): " + GAMMA_READINGS[self.gamma_form],
                "moment": MOMENT_READINGS[self.moment_on] + " (about the flexion axis)",
                "error_index": "eq. (21): ||f_hat - f_ext|| / ||f_ext||, 2-D (normal, "
                "tangential) force of every phalanx stacked",
                "statistics": "mean line and band over the M = 0 cases, dotted min/max over "
                "all M; only equilibria with no joint on a stop (the estimator's balance has "
                "no stop reaction) and converged",
            }
        )
        return d


@dataclass(frozen=True)
class Fig4Result:
    """The Fig. 4 sweep.

    Attributes:
        setup: The parameters.
        error: (3, nG, nF, nf, nM) error index per loaded phalanx and case; NaN where
            the case is excluded (equilibrium on a joint stop, or not converged).
        at_stop: (3, nG, nF, nf, nM) the equilibrium has a joint on a stop.
        converged: (3, nG, nF, nf, nM) the equilibrium solve converged.
        max_residual: Largest equilibrium stationarity over the sweep [N m].
        estimate: (3, nG, nF, nf, nM, 3) the paper's estimate (eq. 19, clipped) of every
            phalanx's normal force [N], per loaded phalanx and case (every case, also
            the excluded ones).
        raw: The same before the clipping of eq. (19) [N].
        normal, tangential: (nG, nF, nf, nM) the true normal and tangential force of the
            loaded phalanx on the object [N] (tangential toward the tip).
        q: (3, nG, nF, nf, nM, n) the equilibrium postures [rad].
    """

    setup: Fig4Setup
    error: np.ndarray
    at_stop: np.ndarray
    converged: np.ndarray
    max_residual: float
    estimate: np.ndarray | None = None
    raw: np.ndarray | None = None
    normal: np.ndarray | None = None
    tangential: np.ndarray | None = None
    q: np.ndarray | None = None

    def curves(self) -> dict[str, dict[str, np.ndarray]]:
        """Per phalanx, per gamma: mean, min and max over M = 0 (the band) and min, max
        over every M (the dotted lines); NaN where no case is left."""
        m0 = self.setup.moments.index(0.0)
        nG = len(self.setup.gammas)
        out = {}
        with warnings.catch_warnings():  # all-NaN rows (every case on a stop) stay NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            for j, name in enumerate(PHALANX_NAMES):
                zero = self.error[j][..., m0].reshape(nG, -1)
                every = self.error[j].reshape(nG, -1)
                out[name] = {
                    "mean": np.nanmean(zero, axis=1),
                    "band_min": np.nanmin(zero, axis=1),
                    "band_max": np.nanmax(zero, axis=1),
                    "all_min": np.nanmin(every, axis=1),
                    "all_max": np.nanmax(every, axis=1),
                    "mean_all_M": np.nanmean(every, axis=1),
                    "cases_kept": np.sum(np.isfinite(every), axis=1),
                }
        return out

    def summary(self) -> dict:
        """Our numbers beside the paper's (see :data:`PAPER_FIG4`)."""
        curves = self.curves()
        g = np.asarray(self.setup.gammas)
        small = np.abs(g) <= 0.3 + 1e-12
        m0 = self.setup.moments.index(0.0)
        zero_g = np.isclose(g, 0.0)
        ours = {}
        for j, name in enumerate(PHALANX_NAMES):
            c = curves[name]
            e0 = self.error[j][zero_g][..., m0]
            ours[name] = {
                "max_error_at_gamma_0_M_0": float(np.nanmax(e0)) if np.any(zero_g) else None,
                "worst_case_abs_gamma_le_0.3_M_0": float(np.nanmax(c["band_max"][small])),
                "worst_case_abs_gamma_le_0.3_all_M": float(np.nanmax(c["all_max"][small])),
                "largest_mean_error_M_0": float(np.nanmax(c["mean"])),
                "largest_mean_error_all_M": float(np.nanmax(c["mean_all_M"])),
                "cases": int(self.error[j].size),
                "excluded_at_stop": int(np.sum(self.at_stop[j])),
                "excluded_not_converged": int(np.sum(~self.converged[j])),
            }
        return {
            "paper": PAPER_FIG4,
            "ours": ours,
            "max_equilibrium_residual_Nm": self.max_residual,
        }

    def to_dict(self) -> dict:
        """Setup, summary and curves, JSON-ready."""
        return {
            "reading": self.setup.reading(),
            "summary": self.summary(),
            "gamma_rad": self.setup.gammas,
            "curves": self.curves(),
        }


def fig4_sweep(setup: Fig4Setup | None = None, *, progress: bool | None = None) -> Fig4Result:
    """Run the Sec. V protocol (see :class:`Fig4Setup` for the reading).

    For each loaded phalanx, every combination of ``gamma``, ``F``, ``f`` and ``M`` is
    solved for its equilibrium (started from the free closure ``q*(f)``), then the
    paper's estimator (eq. 19) runs on the posture and tendon force.
    """
    setup = setup or Fig4Setup()
    finger = setup.finger()
    lig = setup.ligament()
    r = np.full(finger.n, setup.r)
    solver = QuasiStaticSolver(finger, lig, r)
    estimator = ContactEstimator(finger, lig, r, method="paper")
    grid = np.meshgrid(setup.gammas, setup.forces, setup.tendon, setup.moments, indexing="ij")
    shape = grid[0].shape
    G, F, f, M = (a.ravel() for a in grid)
    free = solver.free_closure(np.asarray(setup.tendon))
    tendon_index = np.array([setup.tendon.index(v) for v in f])
    q_free = free.q[tendon_index]
    N = len(G)
    Fn, Ft = true_force(setup, F, G)
    error = np.full((3, N), np.nan)
    estimate = np.zeros((3, N, 3))
    raw = np.zeros((3, N, 3))
    postures = np.zeros((3, N, finger.n))
    at_stop = np.zeros((3, N), bool)
    conv = np.zeros((3, N), bool)
    worst = 0.0
    chunks = [(j, s) for j in range(3) for s in range(0, N, 2000)]
    for j, s in progress_bar(chunks, progress, total=len(chunks), desc="Fig. 4 sweep"):
        sl = slice(s, min(N, s + 2000))
        n_ = sl.stop - sl.start
        normal = np.zeros((n_, 3))
        tangential = np.zeros((n_, 3))
        normal[:, j] = Fn[sl]
        tangential[:, j] = Ft[sl]
        moment = _moment_on_object(setup.moment_on, j, M[sl])
        loads = Loads.from_contact_forces(finger, normal, tangential, moment)
        eq = solver.equilibrium(f[sl], loads, q0=q_free[sl])
        est = estimator.estimate(eq.q, f[sl])
        err = error_index("stacked", est.forces, j, Fn[sl], Ft[sl])
        keep = eq.converged & eq.interior
        error[j, sl] = np.where(keep, err, np.nan)
        estimate[j, sl] = est.forces
        raw[j, sl] = est.raw
        postures[j, sl] = eq.q
        at_stop[j, sl] = ~eq.interior
        conv[j, sl] = eq.converged
        worst = max(worst, float(np.max(eq.max_residual)))
    return Fig4Result(
        setup=setup,
        error=error.reshape((3, *shape)),
        at_stop=at_stop.reshape((3, *shape)),
        converged=conv.reshape((3, *shape)),
        max_residual=worst,
        estimate=estimate.reshape((3, *shape, 3)),
        raw=raw.reshape((3, *shape, 3)),
        normal=Fn.reshape(shape),
        tangential=Ft.reshape(shape),
        q=postures.reshape((3, *shape, finger.n)),
    )


def true_force(setup: Fig4Setup, F, gamma) -> tuple[np.ndarray, np.ndarray]:
    """The loaded phalanx's normal and tangential force on the object [N] for magnitudes
    ``F`` [N] and inclinations ``gamma`` [rad] under ``setup.gamma_form``."""
    F, gamma = np.asarray(F, float), np.asarray(gamma, float)
    if setup.gamma_form == "angle":
        return F * np.cos(gamma), F * np.sin(gamma)
    return F, F * np.sin(gamma)


def _moment_on_object(where: str, j: int, M: np.ndarray) -> np.ndarray:
    """(N, 3) moments on the object (``Loads.from_contact_forces`` convention: the
    finger feels the opposite) for a moment ``M`` [N m] on the finger read as ``where``
    (:data:`MOMENT_READINGS`) with the force on phalanx ``j``."""
    out = np.zeros((len(M), 3))
    if where == "distal":
        out[:, 2] = -M
    else:
        out[:, j] = -M
        if where == "joint" and j > 0:
            out[:, j - 1] = M  # the joint's reaction on the link before
    return out


def plot_fig4(result: Fig4Result, path) -> Path:
    """Three panels (proximal, medial, distal): mean line and band over M = 0, dotted
    min/max over every M (PNG)."""
    plt = pyplot("plotting the figures")
    g = np.asarray(result.setup.gammas)
    curves = result.curves()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), sharey=True)
    for ax, (label, name) in zip(axes, zip("abc", PHALANX_NAMES)):
        c = curves[name]
        ax.fill_between(
            g, c["band_min"], c["band_max"], color="tab:blue", alpha=0.25, label="band, M = 0"
        )
        ax.plot(g, c["mean"], color="tab:blue", lw=2, label="mean, M = 0")
        ax.plot(g, c["all_min"], ":", color="k", lw=1, label="min / max, all M")
        ax.plot(g, c["all_max"], ":", color="k", lw=1)
        ax.axhline(
            PAPER_FIG4["largest_mean_error"][name],
            color="tab:red",
            lw=0.8,
            ls="--",
            label="paper: largest mean",
        )
        ax.set_title(f"({label}) force on the {name} phalanx", fontsize=10)
        ax.set_xlabel("gamma [rad]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("error index, eq. (21)")
    axes[0].legend(fontsize=7, loc="upper left")
    return save_figure(fig, path)


def write_fig4(result: Fig4Result, out) -> list[Path]:
    """Write ``fig4.png`` and ``fig4.json`` for a sweep under ``out``; returns the paths."""
    return write_outputs(out, "fig4", result.to_dict(), lambda path: plot_fig4(result, path))


def reproduce_fig4(out, *, quick: bool = False, progress: bool | None = None) -> list[Path]:
    """Run the sweep (:meth:`Fig4Setup.quick` grid if ``quick``) and write ``fig4.png``
    and ``fig4.json`` under ``out``; returns the paths."""
    res = fig4_sweep(Fig4Setup.quick() if quick else Fig4Setup(), progress=progress)
    return write_fig4(res, out)
