"""Fig. 3 of the paper: why the naive pseudo-inverse puts forces off the finger.

A 3-DoF finger of equal phalanges with pin joints wraps a sphere, touching it at the
middle of every phalanx; the medial and distal phalanges push on it with equal normal
forces ``F``. The naive estimate (eq. 6, minimum-norm full planar wrenches, moments
scaled by a length ``lc``) is compared with the paper's (eq. 19), which returns the
true forces. A naive force is "off the phalanx" when its line of action misses the
phalanx's body, its collision shapes (H1 asks for forces on the phalanx body; see
:func:`handmodel.description.planes.line_gap`); where the line crosses the phalanx
axis is reported too. The verdict depends on ``lc``: :func:`fig3_lc_sweep`. Everything is SI
(the paper's mm / N mm values are converted where they are read); plotting needs
matplotlib (``handmodel[plot]``), imported only when used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._optional import pyplot, save_figure
from ..designs import softhand
from ..estimation.estimator import ContactEstimator
from ..exceptions import ParameterError
from ..model.finger import Finger
from ..terms.elastic import LinearSpring
from ._common import PHALANX_NAMES, write_outputs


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
        pinv_off_phalanx: (3,) each naive force's line of action misses its phalanx's
            body (collision shapes): ``pinv_gap > 0``.
        lc: The moment scale of the naive estimate's minimum norm [m].
        pinv_gap: (3,) distance between each naive line of action and its phalanx's
            body [m] (0: the line meets the body; NaN: no force).
        pinv_off_axis: (3,) the line crosses the phalanx axis outside the phalanx (the
            cruder criterion of the axis alone).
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
    lc: float = math.nan
    pinv_gap: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    pinv_off_axis: np.ndarray = field(default_factory=lambda: np.zeros(3, bool))
    paper_torque_case: dict = field(default_factory=dict)

    @property
    def pinv_magnitudes(self) -> np.ndarray:
        """(3,) magnitude of each naive force [N]."""
        return np.hypot(self.pinv_wrenches[:, 0], self.pinv_wrenches[:, 1])

    def _bodies(self) -> dict:
        """Per phalanx link, its collision shapes: kind, size [m], placement [m]."""
        from ..description.geometry import shapes

        return {
            link: [
                {"kind": sh.kind, "size": sh.size, "transform": sh.transform}
                for sh in shapes(self.finger.robot, link, "collision")
            ]
            for link in self.finger.phalanges
        }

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
                "lc_m": self.lc,
                "lc": "moment scale of the naive minimum norm: moments enter as M / lc",
                "phalanx_body": "the phalanges' collision shapes (URDF)",
                "phalanx_collision_shapes": self._bodies(),
                "off_phalanx": "the naive force's line of action (with the flexion axis: a "
                "plane) misses the phalanx's collision geometry",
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
                "line_of_action_gap_to_body_m": self.pinv_gap,
                "off_phalanx": self.pinv_off_phalanx,
                "off_axis": self.pinv_off_axis,
            },
            "paper_printed_torque_case": self.paper_torque_case,
        }


def _fig3_finger(L: float) -> Finger:
    from ..description import urdf as _urdf

    text = softhand.finger_urdf(3, L=L, rolling=False, name="fig3_finger")
    return Finger.from_description(_urdf.load(text, from_string=True), name="fig3_finger")


def _pinv_estimate(finger: Finger, q: np.ndarray, tau: np.ndarray, lc: float):
    """Naive (moment scale ``lc`` [m]) and paper estimates for a posture and a target
    ``tau``: the springs are linear, at rest at ``q = 0``, with stiffness such that
    ``r f - k q = tau``."""
    r = np.full(finger.n, 0.02)
    f = 10.0
    k = (r * f - tau) / q
    if np.any(k < 0):  # pragma: no cover - the defaults keep k positive
        raise ParameterError(f"the Fig. 3 tendon is too weak for tau = {tau}")
    spring = LinearSpring(k)
    naive = ContactEstimator(finger, spring, r, method="pinv", characteristic_length=lc).estimate(
        q, f
    )
    paper = ContactEstimator(finger, spring, r, method="paper").estimate(q, f)
    return naive, paper, spring, r, f


def line_of_action_gaps(finger: Finger, q, wrenches) -> np.ndarray:
    """(m,) distance between each phalanx's body (its collision shapes) and the line of
    action of a planar wrench on it [m]: 0 where they meet, NaN for a zero force.

    Args:
        finger: The finger (its description gives the collision shapes).
        q: (n,) posture [rad].
        wrenches: (m, 3) per phalanx, at its contact point: force along the phalanx,
            along the contact normal [N], moment about the flexion axis [N m] (as
            :class:`handmodel.estimation.problem.PinvDetails`).

    The line is the set of points ``x`` where the force acting alone gives the moment
    about the contact point ``c``: ``a . ((x - c) x F) = M`` with ``a`` the flexion axis.
    """
    from ..description.planes import line_gap

    _, rotations, _ = finger.kinematics(np.asarray(q, float))
    wrenches = np.asarray(wrenches, float)
    out = np.full(finger.m, np.nan)
    for k in range(finger.m):
        Fu, Fn, M = wrenches[k]
        F = Fu * finger.phalanx_directions[k] + Fn * finger.contact_directions_local[k]
        size = float(np.linalg.norm(F))
        if size < 1e-12:
            continue
        a = rotations[0, k].T @ finger.flexion_axis  # link frame
        normal = np.cross(F, a) / size  # unit: F is in the flexion plane
        point = finger.contact_points_local[k] + (M / size) * normal
        out[k] = line_gap(finger.robot, finger.phalanges[k], point, F, a, source="collision")
    return out


def fig3_case(
    L: float = 0.04, F: float = 1.0, angle: float = math.pi / 4, lc: float | None = None
) -> Fig3Result:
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
        lc: Moment scale of the naive minimum norm [m]; default ``L`` (the pinv
            method's default, the mean phalanx length).
    """
    if not (0 < angle <= math.pi / 2) or not (L > 0) or not (F > 0):
        raise ParameterError("fig3_case needs L > 0 [m], F > 0 [N] and 0 < angle <= pi/2")
    lc = L if lc is None else float(lc)
    if not lc > 0:
        raise ParameterError(f"lc must be > 0 [m], got {lc}")
    finger = _fig3_finger(L)
    q = np.full(3, angle)
    true = np.array([0.0, F, F])
    tau = finger.reduced_jacobian(q) @ true
    points = finger.contact_points(q)
    dirs = finger.contact_directions(q)
    radius = (L / 2) / math.tan(angle / 2)
    centre = points[0] + radius * dirs[0]
    naive, paper, *_ = _pinv_estimate(finger, q, tau, lc)
    printed = np.array([0.0, L * F / 2, L * F / 2])
    naive_p, paper_p, *_ = _pinv_estimate(finger, q, printed, lc)
    gaps = line_of_action_gaps(finger, q, naive.details.wrenches)
    gaps_p = line_of_action_gaps(finger, q, naive_p.details.wrenches)
    printed_case = {
        "tau_Nm": printed,
        "pinv_magnitude_N": np.hypot(
            naive_p.details.wrenches[:, 0], naive_p.details.wrenches[:, 1]
        ),
        "pinv_line_of_action_offset_m": naive_p.details.line_offset,
        "pinv_line_of_action_gap_to_body_m": gaps_p,
        "pinv_off_phalanx": gaps_p > 0,
        "pinv_off_axis": naive_p.details.off_phalanx,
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
        pinv_wrenches=naive.details.wrenches,
        pinv_offset=naive.details.line_offset,
        pinv_off_phalanx=gaps > 0,
        lc=lc,
        pinv_gap=gaps,
        pinv_off_axis=naive.details.off_phalanx,
        paper_torque_case=printed_case,
    )


def _finger_polyline(finger: Finger, q) -> tuple[np.ndarray, np.ndarray]:
    """Joint and tip positions in the flexion plane (x, z) [m], and the in-plane unit
    vectors along each phalanx."""
    origins, rot, _ = finger.kinematics(q)
    ends = finger.phalanx_ends
    tips = origins[0] + np.einsum("kij,kj->ki", rot[0], ends)
    joints = np.vstack([origins[0], tips[-1:]])
    u = np.einsum("kij,kj->ki", rot[0], finger.phalanx_directions)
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
        _draw_bodies(ax, fg, q)
        ax.plot(xy[:, 0], xy[:, 1], "-", color="0.2", lw=1, zorder=1)
        ax.plot(xy[:-1, 0], xy[:-1, 1], "o", color="white", mec="0.2", ms=7, zorder=2)
        ax.set_title(title, fontsize=10)
        ax.set_aspect("equal")
        ax.locator_params(nbins=5)
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("z [m]")
    _draw_true(axes[0], result, pts, n, scale)
    crossings = _draw_naive(axes[1], result, xy, u, pts, n, scale)
    every = np.vstack([xy, *crossings]) if crossings else xy
    c = result.centre[[0, 2]]
    lo = np.minimum(every.min(0), c - result.radius) - 0.4 * result.L
    hi = np.maximum(every.max(0), c + result.radius) + 0.4 * result.L
    axes[0].set_xlim(lo[0], hi[0])
    axes[0].set_ylim(lo[1], hi[1])
    fig.suptitle(
        "Fig. 3: forces of the phalanges on the sphere\nnaive forces (moment scale "
        f"lc = {1e3 * result.lc:g} mm) on their lines of action (dotted), judged against "
        "the phalanx bodies (collision boxes)",
        fontsize=10,
    )
    return save_figure(fig, path)


def _draw_bodies(ax, fg: Finger, q) -> None:
    """The phalanges' collision boxes cut by the flexion plane (x, z)."""
    from matplotlib.patches import Polygon

    from ..description.geometry import shapes

    origins, rotations, _ = fg.kinematics(q)
    for k, link in enumerate(fg.phalanges):
        for box in (sh for sh in shapes(fg.robot, link, "collision") if sh.kind == "box"):
            hx, _, hz = np.asarray(box.size) / 2
            corners = np.array([[-hx, 0, -hz], [hx, 0, -hz], [hx, 0, hz], [-hx, 0, hz]])
            T = box.transform
            world = (corners @ T[:3, :3].T + T[:3, 3]) @ rotations[0, k].T + origins[0, k]
            ax.add_patch(
                Polygon(world[:, [0, 2]], closed=True, fc="#9ab7d3", ec="0.2", lw=0.6, zorder=1)
            )


def _draw_true(ax, result: Fig3Result, pts, n, scale: float) -> None:
    """Panel (a): the true forces as arrows, the paper's estimate as crosses."""
    for k in range(3):
        lam = result.true_forces[k]
        if lam > 0:
            ax.annotate(
                "",
                xy=pts[k] + scale * lam * n[k],
                xytext=pts[k],
                arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 2},
            )
        est = result.paper[k]
        ax.plot(*pts[k], "x", color="tab:green" if est > 0 else "0.5", ms=8)
    ax.annotate(f"F = {result.F:g} N", pts[2] + scale * result.F * n[2], fontsize=8)
    ax.text(
        0.02,
        0.02,
        "true:  " + ", ".join(f"{v:.2f}" for v in result.true_forces) + " N\n"
        "eq. 19: " + ", ".join(f"{v:.2f}" for v in result.paper) + " N",
        transform=ax.transAxes,
        fontsize=8,
        family="monospace",
    )


def _draw_naive(ax, result: Fig3Result, xy, u, pts, n, scale: float) -> list[np.ndarray]:
    """Panel (b): each naive force on its line of action, from where that line crosses
    the phalanx axis; returns those crossings (x, z) [m]."""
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
        ax.plot(ext[:, 0], ext[:, 1], "-", color="0.6", lw=0.8, zorder=0)
        d = vec / np.linalg.norm(vec)
        line = np.array([base - 2 * result.L * d, base + 2 * result.L * d])
        ax.plot(line[:, 0], line[:, 1], ":", color="tab:red", lw=1)
        ax.annotate(
            "",
            xy=base + scale * vec,
            xytext=base,
            arrowprops={"arrowstyle": "-|>", "color": "tab:red", "lw": 2},
        )
        ax.plot(*base, ".", color="tab:red")
        ax.annotate(
            PHALANX_NAMES[k],
            base,
            xytext=(4, -10),
            textcoords="offset points",
            fontsize=8,
            color="tab:red",
        )
    verdicts = [
        f"{PHALANX_NAMES[k]:<8} {result.pinv_magnitudes[k]:.2f} N, "
        + (
            f"misses its body by {1e3 * result.pinv_gap[k]:.0f} mm"
            if result.pinv_off_phalanx[k]
            else "meets its body"
        )
        for k in range(3)
    ]
    ax.text(
        0.02,
        0.02,
        "\n".join(verdicts),
        transform=ax.transAxes,
        fontsize=8,
        family="monospace",
        color="tab:red",
    )
    return crossings


#: Moment scales of :func:`fig3_lc_sweep` [m].
LC_SWEEP = (0.0025, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16)


def fig3_lc_sweep(lcs=LC_SWEEP, **case) -> list[dict]:
    """The naive estimate of the Fig. 3 case for several moment scales ``lc`` [m]:
    per ``lc``, each naive force's magnitude [N], the gap of its line of action to its
    phalanx's body [m], whether it misses the body and whether it misses the axis.

    Args:
        lcs: Moment scales [m], each > 0.
        **case: Passed to :func:`fig3_case` (``L``, ``F``, ``angle``).
    """
    rows = []
    for lc in lcs:
        res = fig3_case(lc=lc, **case)
        rows.append(
            {
                "lc_m": float(lc),
                "magnitude_N": res.pinv_magnitudes,
                "gap_to_body_m": res.pinv_gap,
                "off_phalanx": res.pinv_off_phalanx,
                "off_axis": res.pinv_off_axis,
            }
        )
    return rows


def lc_table(rows: list[dict]) -> str:
    """A Markdown table of :func:`fig3_lc_sweep` rows (magnitudes, gaps in mm)."""
    out = [
        "| lc [mm] | naive \\|F\\| [N] (prox / med / dist) | gap of the line of action to "
        "the body [mm] | off the body | off the axis |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        mags = " / ".join(f"{v:.3f}" for v in r["magnitude_N"])
        gaps = " / ".join(f"{1e3 * v:.1f}" for v in r["gap_to_body_m"])
        off = sum(bool(v) for v in r["off_phalanx"])
        axis = sum(bool(v) for v in r["off_axis"])
        out.append(f"| {1e3 * r['lc_m']:g} | {mags} | {gaps} | {off} of 3 | {axis} of 3 |")
    return "\n".join(out) + "\n"


def write_fig3(result: Fig3Result, out) -> list[Path]:
    """Write ``fig3.png`` and ``fig3.json`` for a case under ``out``; returns the paths."""
    data = result.to_dict()
    data["lc_sweep"] = fig3_lc_sweep(L=result.L, F=result.F, angle=float(result.q[0]))
    return write_outputs(out, "fig3", data, lambda path: plot_fig3(result, path))


def reproduce_fig3(out, *, quick: bool = False, progress: bool | None = None) -> list[Path]:
    """Write ``fig3.png`` and ``fig3.json`` under ``out`` (``quick`` and ``progress`` are
    accepted for the common signature; the case is a single posture); returns the paths."""
    return write_fig3(fig3_case(), out)
