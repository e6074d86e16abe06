"""Reproductions of the paper's simulation figures: Fig. 3 and Fig. 4.

* **Fig. 3** (why the pseudo-inverse fails): a 3-DoF finger of equal phalanges with pin
  joints wraps a sphere, touching it at the middle of every phalanx; the medial and
  distal phalanges push on it with equal normal forces ``F``. The naive estimate (eq. 6,
  minimum-norm full planar wrenches) is compared with the paper's (eq. 19).
* **Fig. 4** (sensitivity to H1*, H2*): the Sec. V protocol on a 3-phalanx SoftHand
  finger. One phalanx at a time pushes on the object with ``F (n + sin(gamma) u)`` (the
  paper's ``f_ext = [1, sin(gamma)] F`` in normal and tangential components) and a
  moment ``M``; the quasi-static solver finds the posture; the paper's estimator runs on
  ``(q, f)``; the error index is eq. (21).

Everything here is SI; the paper's mm / N mm values are converted where they are read.
Plotting needs matplotlib (``handmodel[plot]``), progress bars tqdm
(``handmodel[progress]``); both are imported only when used.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import softhand
from .._optional import progress as progress_bar
from .._optional import pyplot, save_figure
from ..elastic import LinearSpring, SoftHandLigament
from ..estimator import ContactEstimator
from ..exceptions import ParameterError
from ..finger import Finger
from .quasistatic import Loads, QuasiStaticSolver

#: The paper's statements about Fig. 4 (Sec. V), for side-by-side reporting.
PAPER_FIG4 = {
    "error_at_gamma_0": 0.0,
    "worst_case_bound_for_abs_gamma_le_0.3": 0.5,
    "largest_mean_error": {"proximal": 0.6, "medial": 0.8, "distal": 1.0},
}
PHALANX_NAMES = ("proximal", "medial", "distal")


def _write_outputs(out, name: str, data: dict, plot) -> list[Path]:
    """Write ``<name>.json`` and, through ``plot(path)``, ``<name>.png`` under ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    js = out / f"{name}.json"
    _write_json(js, data)
    return [plot(out / f"{name}.png"), js]


def _write_json(path: Path, data: dict) -> None:
    def default(o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        raise TypeError(type(o).__name__)

    path.write_text(json.dumps(data, indent=2, default=default, allow_nan=True) + "\n")


# ====================================================================== Fig. 3
@dataclass(frozen=True)
class Fig3Result:
    """The Fig. 3 case and both estimates.

    Attributes:
        finger: The 3-DoF pin-joint finger.
        L: Phalanx length [m].
        F: Normal force of the medial and distal phalanges on the sphere [N].
        q: (3,) joint angles [rad] (pin joints: the relative angles).
        centre: (3,) sphere centre in the base frame [m]; radius: its radius [m].
        true_forces: (3,) normal force of each phalanx on the sphere [N].
        tau: (3,) generalised force ``r f - E(q)`` the contacts explain [N m].
        paper: (3,) the paper's estimate (eq. 19) [N].
        pinv_wrenches: (3, 3) naive estimate per phalanx: force along the phalanx,
            along the normal [N], moment about the flexion axis at the midpoint [N m].
        pinv_offset: (3,) where each naive force's line of action crosses the phalanx
            axis, from the midpoint toward the tip [m].
        pinv_off_phalanx: (3,) that crossing is outside the phalanx.
        paper_torque_case: The same finger with the torque the paper prints,
            ``[0, L F/2, L F/2]`` (as a check; see :func:`fig3_case`).
    """

    finger: Finger
    L: float
    F: float
    q: np.ndarray
    centre: np.ndarray
    radius: float
    true_forces: np.ndarray
    tau: np.ndarray
    paper: np.ndarray
    pinv_wrenches: np.ndarray
    pinv_offset: np.ndarray
    pinv_off_phalanx: np.ndarray
    paper_torque_case: dict = field(default_factory=dict)

    @property
    def pinv_magnitudes(self) -> np.ndarray:
        """(3,) magnitude of each naive force [N]."""
        return np.hypot(self.pinv_wrenches[:, 0], self.pinv_wrenches[:, 1])

    def to_dict(self) -> dict:
        """The numbers, JSON-ready, in SI units."""
        return {
            "setup": {
                "finger": "softhand.finger_urdf(3, L, rolling=False): pin joints, equal phalanges",
                "L_m": self.L,
                "F_N": self.F,
                "q_rad": self.q,
                "sphere_centre_m": self.centre,
                "sphere_radius_m": self.radius,
                "convention": "forces the phalanges exert on the sphere; moments about the "
                "flexion axis; offsets along the phalanx from its midpoint toward the tip",
            },
            "true_normal_forces_N": self.true_forces,
            "tau_Nm": self.tau,
            "paper_estimate_N": self.paper,
            "pinv": {
                "force_along_phalanx_N": self.pinv_wrenches[:, 0],
                "force_normal_N": self.pinv_wrenches[:, 1],
                "moment_at_midpoint_Nm": self.pinv_wrenches[:, 2],
                "magnitude_N": self.pinv_magnitudes,
                "line_of_action_offset_m": self.pinv_offset,
                "off_phalanx": self.pinv_off_phalanx,
            },
            "paper_printed_torque_case": self.paper_torque_case,
        }


def _fig3_finger(L: float) -> Finger:
    from .. import urdf as _urdf

    text = softhand.finger_urdf(3, L=L, rolling=False, name="fig3_finger")
    return Finger.from_description(_urdf.load(text, from_string=True), name="fig3_finger")


def _pinv_estimate(finger: Finger, q: np.ndarray, tau: np.ndarray):
    """Naive and paper estimates for a posture and a target ``tau``: the springs are
    linear, at rest at ``q = 0``, with stiffness such that ``r f - k q = tau``."""
    r = np.full(finger.n, 0.02)
    f = 10.0
    k = (r * f - tau) / q
    if np.any(k < 0):  # pragma: no cover - the defaults keep k positive
        raise ParameterError(f"the Fig. 3 tendon is too weak for tau = {tau}")
    spring = LinearSpring(k)
    naive = ContactEstimator(finger, spring, r, method="pinv").estimate(q, f)
    paper = ContactEstimator(finger, spring, r, method="paper").estimate(q, f)
    return naive, paper, spring, r, f


def fig3_case(L: float = 0.04, F: float = 1.0, angle: float = math.pi / 4) -> Fig3Result:
    """The Fig. 3 grasp.

    Every joint is bent by ``angle``, so the three phalanx midpoints lie on one circle
    (the sphere's section): its centre is on the palmar normals through the midpoints,
    at the radius ``(L/2) / tan(angle/2)``. The medial and distal phalanges push on the
    sphere with ``F``, the proximal one touches it without force. The finger's springs
    are linear (rest at 0) with stiffness chosen so that the posture is the equilibrium
    under a 10 N tendon with 20 mm moment arms: ``r f - k q = J_r^T [0, F, F]``.

    The paper prints the generalised force of this case as ``[0, -L F/2, -L F/2]``, which
    no sphere grasp of three equal phalanges produces (the distal force also loads the
    first two joints); the naive estimate for that torque at the same posture is
    reported too (``paper_torque_case``).

    Args:
        L: Phalanx length [m].
        F: Force of the medial and distal phalanges on the sphere [N].
        angle: Joint angle [rad], in (0, pi/2].
    """
    if not (0 < angle <= math.pi / 2) or not (L > 0) or not (F > 0):
        raise ParameterError("fig3_case needs L > 0 [m], F > 0 [N] and 0 < angle <= pi/2")
    finger = _fig3_finger(L)
    q = np.full(3, angle)
    true = np.array([0.0, F, F])
    tau = finger.reduced_jacobian(q) @ true
    points = finger.contact_points(q)
    dirs = finger.contact_directions(q)
    radius = (L / 2) / math.tan(angle / 2)
    centre = points[0] + radius * dirs[0]
    naive, paper, *_ = _pinv_estimate(finger, q, tau)
    printed = np.array([0.0, L * F / 2, L * F / 2])
    naive_p, paper_p, *_ = _pinv_estimate(finger, q, printed)
    printed_case = {
        "tau_Nm": printed,
        "pinv_magnitude_N": np.hypot(naive_p.wrenches[:, 0], naive_p.wrenches[:, 1]),
        "pinv_line_of_action_offset_m": naive_p.line_offset,
        "pinv_off_phalanx": naive_p.off_phalanx,
        "paper_estimate_raw_N": paper_p.raw,
    }
    return Fig3Result(
        finger=finger,
        L=L,
        F=F,
        q=q,
        centre=centre,
        radius=radius,
        true_forces=true,
        tau=tau,
        paper=paper.forces,
        pinv_wrenches=naive.wrenches,
        pinv_offset=naive.line_offset,
        pinv_off_phalanx=naive.off_phalanx,
        paper_torque_case=printed_case,
    )


def _finger_polyline(finger: Finger, q) -> tuple[np.ndarray, np.ndarray]:
    """Joint and tip positions in the flexion plane (x, z) [m], and the in-plane unit
    vectors along each phalanx."""
    origins, rot, _ = finger.kinematics(q)
    ends = np.array([p.end for p in finger.phalanx_info])
    tips = origins[0] + np.einsum("kij,kj->ki", rot[0], ends)
    joints = np.vstack([origins[0], tips[-1:]])
    u = np.einsum("kij,kj->ki", rot[0], np.array([p.direction for p in finger.phalanx_info]))
    return joints[:, [0, 2]], u[:, [0, 2]]


def plot_fig3(result: Fig3Result, path) -> Path:
    """Draw the finger, the sphere, the true forces and the naive ones along their lines
    of action (PNG)."""
    plt = pyplot("plotting the figures")
    fg, q = result.finger, result.q
    xy, u = _finger_polyline(fg, q)
    pts = fg.contact_points(q)[:, [0, 2]]
    n = fg.contact_directions(q)[:, [0, 2]]
    scale = 0.8 * result.L / max(result.F, result.pinv_magnitudes.max())
    fig, axes = plt.subplots(1, 2, figsize=(10, 5), sharex=True, sharey=True)
    titles = (
        "(a) true forces = paper's estimate (eq. 19)",
        "(b) naive pseudo-inverse (eq. 6)",
    )
    for ax, title in zip(axes, titles):
        c = result.centre[[0, 2]]
        ax.add_patch(plt.Circle(c, result.radius, color="0.85", zorder=0))
        ax.plot(xy[:, 0], xy[:, 1], "-", color="0.2", lw=6, solid_capstyle="round", zorder=1)
        ax.plot(xy[:-1, 0], xy[:-1, 1], "o", color="white", mec="0.2", ms=7, zorder=2)
        ax.set_title(title, fontsize=10)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("z [m]")
    for k in range(3):
        lam = result.true_forces[k]
        if lam > 0:
            axes[0].annotate(
                "",
                xy=pts[k] + scale * lam * n[k],
                xytext=pts[k],
                arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 2},
            )
        est = result.paper[k]
        axes[0].plot(*pts[k], "x", color="tab:green" if est > 0 else "0.5", ms=8)
    crossings = []
    for k in range(3):
        Fu, Fn, _ = result.pinv_wrenches[k]
        vec = Fu * u[k] + Fn * n[k]
        base = pts[k] + result.pinv_offset[k] * u[k]
        if not np.all(np.isfinite(base)) or np.linalg.norm(vec) == 0:
            continue
        crossings.append(base)
        # the phalanx axis, extended to the crossing (thin), and the line of action
        ext = np.array([xy[k], base])
        axes[1].plot(ext[:, 0], ext[:, 1], "-", color="0.6", lw=0.8, zorder=0)
        d = vec / np.linalg.norm(vec)
        line = np.array([base - 2 * result.L * d, base + 2 * result.L * d])
        axes[1].plot(line[:, 0], line[:, 1], ":", color="tab:red", lw=1)
        axes[1].annotate(
            "",
            xy=base + scale * vec,
            xytext=base,
            arrowprops={"arrowstyle": "-|>", "color": "tab:red", "lw": 2},
        )
        axes[1].plot(*base, ".", color="tab:red")
        axes[1].annotate(
            f"{PHALANX_NAMES[k]}: {np.hypot(Fu, Fn):.2f} N"
            + (", off the phalanx" if result.pinv_off_phalanx[k] else ""),
            base,
            xytext=(4, -10),
            textcoords="offset points",
            fontsize=8,
            color="tab:red",
        )
    axes[0].annotate(f"F = {result.F:g} N", pts[2] + scale * result.F * n[2], fontsize=8)
    axes[0].text(
        0.02,
        0.02,
        "true:  " + ", ".join(f"{v:.2f}" for v in result.true_forces) + " N\n"
        "eq. 19: " + ", ".join(f"{v:.2f}" for v in result.paper) + " N",
        transform=axes[0].transAxes,
        fontsize=8,
        family="monospace",
    )
    every = np.vstack([xy, *crossings]) if crossings else xy
    c = result.centre[[0, 2]]
    lo = np.minimum(every.min(0), c - result.radius) - 0.4 * result.L
    hi = np.maximum(every.max(0), c + result.radius) + 0.4 * result.L
    axes[0].set_xlim(lo[0], hi[0])
    axes[0].set_ylim(lo[1], hi[1])
    fig.suptitle(
        "Fig. 3: forces of the phalanges on the sphere; naive forces drawn on their lines "
        "of action (dotted)",
        fontsize=10,
    )
    return save_figure(fig, path)


def write_fig3(result: Fig3Result, out) -> list[Path]:
    """Write ``fig3.png`` and ``fig3.json`` for a case under ``out``; returns the paths."""
    return _write_outputs(out, "fig3", result.to_dict(), lambda path: plot_fig3(result, path))


def reproduce_fig3(out, *, quick: bool = False, progress: bool | None = None) -> list[Path]:
    """Write ``fig3.png`` and ``fig3.json`` under ``out`` (``quick`` and ``progress`` are
    accepted for the common signature; the case is a single posture); returns the paths."""
    return write_fig3(fig3_case(), out)


# ====================================================================== Fig. 4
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
    * the force acts at the phalanx midpoint; ``M`` is a pure moment on the same phalanx.

    Attributes:
        gammas: Force inclinations [rad] (default: 31 steps over [-pi/4, pi/4] plus
            +-0.3, where the paper states its worst case).
        forces: Force magnitudes ``F`` [N].
        tendon: Tendon forces ``f`` [N].
        moments: Moments ``M`` [N m] (0 must be among them).
        L, D: Phalanx and virtual link lengths [m].
        k: Ligament stiffness [N/m]; P: pre-stretch [-]; R_envelope: [m]; beta: [rad];
        ks: [1/rad]; r: tendon moment arm per coordinate [m].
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

    def __post_init__(self) -> None:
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
                "force": "phalanx j pushes on the object with F (n + sin(gamma) u) at its "
                "midpoint (n palmar normal, u along the phalanx toward the tip); the moment M "
                "acts on the same phalanx about the flexion axis",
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
    """

    setup: Fig4Setup
    error: np.ndarray
    at_stop: np.ndarray
    converged: np.ndarray
    max_residual: float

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
    error = np.full((3, N), np.nan)
    at_stop = np.zeros((3, N), bool)
    conv = np.zeros((3, N), bool)
    worst = 0.0
    chunks = [(j, s) for j in range(3) for s in range(0, N, 2000)]
    for j, s in progress_bar(chunks, progress, total=len(chunks), desc="Fig. 4 sweep"):
        sl = slice(s, min(N, s + 2000))
        n_ = sl.stop - sl.start
        normal = np.zeros((n_, 3))
        tangential = np.zeros((n_, 3))
        moment = np.zeros((n_, 3))
        normal[:, j] = F[sl]
        tangential[:, j] = F[sl] * np.sin(G[sl])
        moment[:, j] = -M[sl]  # M on the phalanx; from_contact_forces takes it on the object
        loads = Loads.from_contact_forces(finger, normal, tangential, moment)
        eq = solver.equilibrium(f[sl], loads, q0=q_free[sl])
        est = estimator.estimate(eq.q, f[sl])
        diff = (est.forces - normal) ** 2
        err = np.sqrt(diff.sum(axis=1) + tangential[:, j] ** 2) / np.hypot(
            normal[:, j], tangential[:, j]
        )
        keep = eq.converged & eq.interior
        error[j, sl] = np.where(keep, err, np.nan)
        at_stop[j, sl] = ~eq.interior
        conv[j, sl] = eq.converged
        worst = max(worst, float(np.max(eq.max_residual)))
    return Fig4Result(
        setup=setup,
        error=error.reshape((3, *shape)),
        at_stop=at_stop.reshape((3, *shape)),
        converged=conv.reshape((3, *shape)),
        max_residual=worst,
    )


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
    return _write_outputs(out, "fig4", result.to_dict(), lambda path: plot_fig4(result, path))


def reproduce_fig4(out, *, quick: bool = False, progress: bool | None = None) -> list[Path]:
    """Run the sweep (:meth:`Fig4Setup.quick` grid if ``quick``) and write ``fig4.png``
    and ``fig4.json`` under ``out``; returns the paths."""
    res = fig4_sweep(Fig4Setup.quick() if quick else Fig4Setup(), progress=progress)
    return write_fig4(res, out)
