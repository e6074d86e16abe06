"""The paper's grasp experiments (Fig. 10-11) in MuJoCo: estimates against true forces.

Runs the gripper of :mod:`handmodel.sim.mujoco` on the paper's cylinders, compares the
estimator's normal forces with MuJoCo's true contact forces projected on each phalanx's
palmar normal, and writes the table and figures.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import progress as progress_bar
from .._optional import pyplot, save_figure
from ..description import urdf
from ..description.geometry import shapes
from ..designs import softhand
from ..estimation.estimator import ContactEstimator
from ..exceptions import ParameterError, ViewerError
from ..sim.grippers import Actuation
from ..sim.mujoco.deformable import placed_rig
from ..sim.mujoco.objects import (
    CONTACT_THRESHOLD,
    OBJECTS,
    SIDES,
    GraspObject,
    SimSettings,
)
from ..sim.mujoco.placed import PALM_FACE, PLACED_SETTINGS, PlacedGraspRecord
from ..sim.mujoco.record import GraspRecord, gripper_fingers
from ..sim.mujoco.rig import GripperRig
from ._common import write_json


# ---------------------------------------------------------------------- estimation
@dataclass(frozen=True)
class GraspComparison:
    """Estimated against true normal force per phalanx over a grasp.

    Attributes:
        record: The simulation.
        method: The estimator's method.
        estimated: (T, 2, m) estimated normal force [N].
        true_normal: (T, 2, m) true force projected on the phalanx's palmar normal [N].
        true_tangential: (T, 2, m) true force along the phalanx (distal positive) [N].
        valid: (T, 2) the estimator's validity flag.
        threshold: Contact threshold [N].
    """

    record: GraspRecord
    method: str
    estimated: np.ndarray
    true_normal: np.ndarray
    true_tangential: np.ndarray
    valid: np.ndarray
    threshold: float = CONTACT_THRESHOLD

    def in_contact(self, sample: int = -1) -> tuple[np.ndarray, np.ndarray]:
        """(true, estimated) (2, m) contact flags at a sample (force above threshold)."""
        return (
            self.true_normal[sample] > self.threshold,
            self.estimated[sample] > self.threshold,
        )

    def rms_error(self) -> np.ndarray:
        """(2,) RMS over all samples and phalanges of estimated - true normal [N]."""
        e = self.estimated - self.true_normal
        return np.sqrt(np.mean(e**2, axis=(0, 2)))

    def relative_error(self, sample: int = -1) -> np.ndarray:
        """(2,) eq. (21) at a sample: ``|est - true| / |true|`` over the phalanges
        (NaN where the true forces are all zero)."""
        num = np.linalg.norm(self.estimated[sample] - self.true_normal[sample], axis=-1)
        den = np.linalg.norm(self.true_normal[sample], axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > 0, num / den, np.nan)

    def summary(self) -> dict:
        """Numbers for JSON: per finger, the final forces, contacts and errors (the
        balance with the simulation's own parameters)."""
        rec = self.record
        out: dict[str, Any] = {
            "object": None if rec.object is None else _plain(rec.object),
            "tendon_force_final_N": float(rec.f[-1]),
            "method": self.method,
            "contact_threshold_N": self.threshold,
            "max_penetration_m": float(rec.penetration.max()),
            "max_equality_error_rad": float(rec.equality_error.max()),
            "limit_active_at_end": bool(rec.limit_active[-1]),
            "final_speed_rad_s": float(rec.speed[-1]),
            "at_rest": rec.at_rest,
            "rest_speed_rad_s": rec.settings.rest_speed,
            "hold_s": float(rec.time[-1] - rec.settings.ramp_time),
            "fingers": {},
        }
        margin = rec.limit_margin()
        hold = rec.hold
        true_c, est_c = self.in_contact()
        rms, rel = self.rms_error(), self.relative_error()
        for s_i, side in enumerate(SIDES):
            bal = rec.balance(side)
            rf = np.linalg.norm(np.asarray(rec.params.r) * rec.f[-1])
            out["fingers"][side] = {
                "phalanges": list(rec.phalanges[s_i][1]),
                "relative_angles_final_deg": (2 * np.degrees(rec.q[-1, s_i])).tolist(),
                "true_normal_final_N": self.true_normal[-1, s_i].tolist(),
                "true_tangential_final_N": self.true_tangential[-1, s_i].tolist(),
                "true_magnitude_final_N": np.linalg.norm(rec.force[-1, s_i], axis=-1).tolist(),
                "estimated_final_N": self.estimated[-1, s_i].tolist(),
                "in_contact_true": true_c[s_i].tolist(),
                "in_contact_estimated": est_c[s_i].tolist(),
                "contacts_agree": bool(np.array_equal(true_c[s_i], est_c[s_i])),
                "rms_error_N": float(rms[s_i]),
                "relative_error_final": float(rel[s_i]),
                "balance_residual_relative": float(np.linalg.norm(bal) / max(rf, 1e-300)),
                "limit_margin_final_deg": np.degrees(margin[s_i]).tolist(),
                "true_normal_hold_drift_N": float(
                    np.abs(self.true_normal[hold, s_i] - self.true_normal[-1, s_i]).max()
                ),
                "estimate_valid_final": bool(self.valid[-1, s_i]),
            }
        return out


def _plain(obj) -> dict:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def compare(
    record: GraspRecord,
    params: softhand.SoftHandParameters | Actuation | None = None,
    method: str = "paper",
    threshold: float = CONTACT_THRESHOLD,
) -> GraspComparison:
    """Run the estimator on the recorded posture, tendon force and gravity.

    Args:
        record: A grasp simulation.
        params: The model the estimator uses (default: the simulation's own, so that
            only the hypotheses H1*, H2* separate the estimate from the truth).
        method: The estimator's method (:mod:`handmodel.estimation.methods`).
        threshold: Contact threshold [N].
    """
    params = params or record.params
    fingers = record.fingers()
    T = len(record)
    m = len(record.phalanges[0][1])
    est = np.zeros((T, 2, m))
    tn = np.zeros((T, 2, m))
    tt = np.zeros((T, 2, m))
    valid = np.zeros((T, 2), bool)
    for s_i, side in enumerate(SIDES):
        finger = fingers[side]
        estimator = ContactEstimator(finger, params.ligament(), params.r, method=method)
        q = record.q[:, s_i]
        res = estimator.estimate(q, record.f, record.settings.gravity)
        est[:, s_i] = res.forces
        valid[:, s_i] = res.valid
        _, rotations, _ = finger.kinematics(q)
        normal = np.einsum("tkij,kj->tki", rotations, finger.contact_directions_local)
        along = np.einsum("tkij,kj->tki", rotations, finger.phalanx_directions)
        tn[:, s_i] = np.einsum("tkc,tkc->tk", record.force[:, s_i], normal)
        tt[:, s_i] = np.einsum("tkc,tkc->tk", record.force[:, s_i], along)
    return GraspComparison(record, method, est, tn, tt, valid, float(threshold))


# ---------------------------------------------------------------------- figures
def plot_forces(comparisons: Sequence[GraspComparison], path: str | Path, side: str = "left"):
    """Fig. 11 style: estimated (dashed) and true normal force (solid) per phalanx over
    time, one row per object, for one finger. Writes a PNG."""
    plt = pyplot("Grasp figures")
    s_i = SIDES.index(side)
    m = comparisons[0].estimated.shape[2]
    fig, axes = plt.subplots(
        len(comparisons), m, figsize=(3.0 * m, 2.2 * len(comparisons)), sharex=True, squeeze=False
    )
    names = ("proximal", "middle", "distal") if m == 3 else [f"phalanx {j + 1}" for j in range(m)]
    for r, cmp in enumerate(comparisons):
        t = cmp.record.time
        top = max(1e-3, float(max(cmp.true_normal[:, s_i].max(), cmp.estimated[:, s_i].max())))
        for j in range(m):
            ax = axes[r, j]
            ax.plot(t, cmp.true_normal[:, s_i, j], "k-", lw=1.5, label="true (MuJoCo)")
            ax.plot(t, cmp.estimated[:, s_i, j], "r--", lw=1.5, label="estimated")
            ax.set_ylim(-0.05 * top, 1.1 * top)
            ax.grid(alpha=0.3)
            if r == 0:
                ax.set_title(names[j])
            if j == 0:
                ax.set_ylabel(f"{cmp.record.name}\nnormal force [N]")
            if r == len(comparisons) - 1:
                ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{side} finger: estimated vs true normal contact force", fontsize=10)
    return save_figure(fig, path, dpi=80)


def plot_postures(comparisons: Sequence[GraspComparison], path: str | Path):
    """Fig. 10 style: the final posture of both fingers around each object, with the
    true contact forces (black) and the estimated normal forces at the midpoints (red),
    in the flexion plane (x right, z up, palm frame). Writes a PNG."""
    plt = pyplot("Grasp figures")
    from matplotlib.patches import Circle

    fig, axes = plt.subplots(1, len(comparisons), figsize=(3.2 * len(comparisons), 3.0))
    axes = np.atleast_1d(axes)
    for ax, cmp in zip(axes, comparisons):
        rec = cmp.record
        robot = urdf.load(rec.urdf, from_string=True)
        fingers = gripper_fingers(robot)
        if rec.object is not None:
            o = rec.object
            ax.add_patch(
                Circle(
                    o.center,
                    o.extent((1.0, 0.0)),
                    fc="#e8c49a" if o.soft else "#b8bcc8",
                    ec="k",
                    lw=0.8,
                )
            )
        for s_i, side in enumerate(SIDES):
            _draw_finger(ax, robot, fingers[side], cmp, s_i)
        if "object_x" in rec.joint_names:  # placed by the hand: the palm face it meets
            ax.axhline(PALM_FACE, color="0.35", lw=2)
        ax.set_aspect("equal")
        ax.set_xlim(-0.055, 0.055)
        ax.set_ylim(-0.02, 0.075)
        ax.set_title(f"{rec.name}, f = {rec.f[-1]:.1f} N", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("z [m]")
    fig.suptitle(
        f"final postures (fingers staggered in y); force on the object: true (black), "
        f"estimated (red), {_ARROW_SCALE * 1e3:.0f} mm/N",
        fontsize=9,
    )
    return save_figure(fig, path, dpi=80)


#: Arrow length per newton in :func:`plot_postures` [m/N].
_ARROW_SCALE = 0.01


def _draw_finger(ax, robot, fg, cmp: GraspComparison, s_i: int) -> None:
    """One finger's final posture: its collision boxes cut by the flexion plane, the
    true force on each phalanx (black) and the estimated normal force (red, dashed)."""
    from matplotlib.patches import Polygon

    rec, scale = cmp.record, _ARROW_SCALE
    q = rec.q[-1, s_i]
    origins, rotations, _ = fg.kinematics(q)
    for j, ph in enumerate(fg.phalanx_info):
        for box in (sh for sh in shapes(robot, ph.link, "collision") if sh.kind == "box"):
            hx, _, hz = np.asarray(box.size) / 2
            corners = np.array([[-hx, 0, -hz], [hx, 0, -hz], [hx, 0, hz], [-hx, 0, hz]])
            T = box.transform
            world = (corners @ T[:3, :3].T + T[:3, 3]) @ rotations[0, j].T + origins[0, j]
            ax.add_patch(Polygon(world[:, [0, 2]], closed=True, fc="#9ab7d3", ec="k", lw=0.6))
        F = rec.force[-1, s_i, j]
        if np.linalg.norm(F) > 1e-6:
            _arrow(ax, rec.point[-1, s_i, j], scale * F, {"color": "k"})
        lam = cmp.estimated[-1, s_i, j]
        if lam > 1e-6:
            pts, dirs, _ = fg.contact_frames(q)
            _arrow(ax, pts[0, j], scale * lam * dirs[0, j], {"color": "r", "ls": "--"})


def _arrow(ax, start: np.ndarray, vector: np.ndarray, style: dict) -> None:
    """An arrow in the flexion plane (x, z) from ``start`` along ``vector`` [m]."""
    ax.annotate(
        "",
        xy=(start[0] + vector[0], start[2] + vector[2]),
        xytext=(start[0], start[2]),
        arrowprops={"arrowstyle": "->", "lw": 1.2, **style},
    )


# ---------------------------------------------------------------------- reproduction
def table(summaries: Sequence[dict], side: str = "left") -> str:
    """A plain-text table of the per-object results for one finger."""
    head = (
        f"{'object':<9}{'f [N]':>7}  {'true N [N] (prox, mid, dist)':<30}"
        f"{'estimated [N]':<24}{'contact true/est':<18}{'RMS [N]':>8}{'rel. err':>9}"
        f"{'balance':>9}{'prox. margin':>13}"
    )
    lines = [head, "-" * len(head)]
    for s in summaries:
        fs = s["fingers"][side]
        name = "free" if s["object"] is None else s["object"]["name"]

        def flags(v):
            return "".join("x" if b else "." for b in v)

        lines.append(
            f"{name:<9}{s['tendon_force_final_N']:>7.2f}  "
            f"{', '.join(f'{v:5.3f}' for v in fs['true_normal_final_N']):<30}"
            f"{', '.join(f'{v:5.3f}' for v in fs['estimated_final_N']):<24}"
            f"{flags(fs['in_contact_true']) + ' / ' + flags(fs['in_contact_estimated']):<18}"
            f"{fs['rms_error_N']:>8.3f}{fs['relative_error_final']:>9.3f}"
            f"{fs['balance_residual_relative']:>9.1e}"
            f"{fs['limit_margin_final_deg'][0]:>9.1f} deg"
        )
    return "\n".join(lines)


def reproduce_grasps(
    out_dir: str | Path,
    objects: Sequence[str | GraspObject] = tuple(OBJECTS),
    settings: SimSettings | None = None,
    *,
    rig: str = "placed",
    verbose: bool = True,
    progress: bool | None = False,
) -> dict:
    """The paper's Fig. 10-11 in MuJoCo: simulate each grasp, estimate, compare.

    Writes ``grasps_forces.png`` (Fig. 11 style, left finger), ``grasps_postures.png``
    (Fig. 10 style, matplotlib), ``grasps_mujoco.png`` (MuJoCo's offscreen images of the
    final states, when an offscreen OpenGL platform exists) and ``grasps.json`` (per
    object and finger: final true and estimated forces, contacts above
    :data:`CONTACT_THRESHOLD`, RMS error over the run, eq. (21) relative error at the
    end, and the balance residual) into ``out_dir``.

    Args:
        out_dir: Folder for the files (created if missing).
        objects: Names of :data:`OBJECTS` or :class:`GraspObject` instances.
        settings: Integration and loading (default: :data:`PLACED_SETTINGS` for the
            placed rig, palm down; :class:`SimSettings` for the fixed one, palm up).
        rig: ``"placed"``: each object a free body placed by the closing fingers
            (:class:`~handmodel.sim.mujoco.placed.PlacedObjectRig`; ``grasps.json`` then
            also gives its start, end, and the balance of its forces); ``"fixed"``: held
            by a mount in a fixed place (:class:`~handmodel.sim.mujoco.rig.GripperRig`).
        verbose: Print one line per object and the table.
        progress: A progress bar over the objects (``None``: if tqdm is installed).

    Returns:
        The JSON content as a dict.

    Raises:
        ParameterError: ``rig`` is neither ``"placed"`` nor ``"fixed"``.
    """
    if rig not in RIGS:
        raise ParameterError(f"rig must be one of {', '.join(RIGS)}, got {rig!r}")
    settings = settings or (PLACED_SETTINGS if rig == "placed" else SimSettings())
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    comparisons, summaries = [], []
    images, render_note = [], "MuJoCo offscreen images in grasps_mujoco.png"
    for obj in progress_bar(list(objects), progress, desc="grasps", unit="object"):
        sim = placed_rig(obj, settings) if rig == "placed" else GripperRig(obj, settings)
        run = sim.run()
        rec = run.record if isinstance(run, PlacedGraspRecord) else run
        if render_note.startswith("MuJoCo"):
            try:
                images.append(sim.render())
            except ViewerError as e:
                render_note = f"no MuJoCo image ({e}); see grasps_postures.png"
        cmp = compare(rec)
        comparisons.append(cmp)
        summaries.append(cmp.summary())
        if isinstance(run, PlacedGraspRecord):
            summaries[-1]["placement"] = placement_summary(run, cmp)
        if verbose:
            rest = "at rest" if rec.at_rest else "NOT at rest"
            print(
                f"simulated {rec.name}: {len(rec)} samples, {rec.time[-1]:.2f} s, {rest} "
                f"(largest joint speed {rec.speed[-1]:.1e} rad/s)"
            )
    plot_forces(comparisons, out / "grasps_forces.png")
    plot_postures(comparisons, out / "grasps_postures.png")
    if images and len(images) == len(comparisons):
        _save_images(images, [c.record.name for c in comparisons], out / "grasps_mujoco.png")
    result = {
        "description": (
            "Grasp experiments of Fig. 10-11 rebuilt in MuJoCo from softhand.gripper_urdf() "
            "with the object's finger spacing (the same gripper for all). " + _RIG_TEXT[rig] + " "
            "True force: MuJoCo contact forces summed per phalanx, projected on the phalanx "
            "palmar normal. Estimate: the paper's eq. (19) from half angles, tendon force "
            f"and gravity. Contact: normal force > {CONTACT_THRESHOLD} N. RMS: over every "
            "recorded sample and phalanx. Relative error: eq. (21) at the final sample. "
            "Balance: |r f - E - G - sum J^T F_true| / |r f| at the final sample. The hold "
            "lasts until the largest joint speed is below rest_speed (at_rest): the final "
            "sample is a static equilibrium. Limit margin: distance of each relative joint "
            "angle to its nearer limit at the end [deg]. Hold drift: largest change of a "
            "true normal force from the start of the hold to its end [N]."
        ),
        "rig": rig,
        "settings": _plain(settings),
        "images": render_note,
        "objects": summaries,
    }
    write_json(out / "grasps.json", result)
    if verbose:
        print(table(summaries))
        print(render_note)
    return result


def _save_images(images: Sequence[np.ndarray], titles: Sequence[str], path: Path) -> None:
    plt = pyplot("Grasp figures")
    fig, axes = plt.subplots(1, len(images), figsize=(3.2 * len(images), 2.7))
    for ax, img, title in zip(np.atleast_1d(axes), images, titles):
        ax.imshow(img)
        ax.set_title(f"{title} (MuJoCo)", fontsize=9)
        ax.axis("off")
    save_figure(fig, path, dpi=80)


#: The two rigs of :func:`reproduce_grasps`.
RIGS = ("placed", "fixed")

_RIG_TEXT = {
    "placed": (
        "Each object is a free body in the flexion plane (slides x, z, hinge y), palm down "
        "(gravity +z in the palm frame): it rests on a frictionless support off the "
        "centre line, the closing fingers move it, the support is withdrawn at the end of "
        "the ramp and the fingers (and the palm, 16 mm below the finger bases) alone hold "
        "it; 'placement' gives its start, end and the balance of the forces on it. A soft "
        "object is deformable: a rigid core under 16 pads on critically damped radial "
        "springs (deformable.PadRingRig)."
    ),
    "fixed": "Each object is held by a mount in a fixed place, palm up.",
}


def placement_summary(run: PlacedGraspRecord, cmp: GraspComparison) -> dict:
    """Numbers for JSON about an object placed by the hand: mass, start and end of its
    axis, how far the hand moved it, the palm's final force on it, the balance of every
    force on it (contacts and weight, and their moment about its axis), and the largest
    change of a true normal force from the support's release to the end [N]."""
    after = run.record.time > run.release_time
    drift = np.abs(cmp.true_normal[after] - cmp.true_normal[-1]).max()
    return {
        "mass_kg": run.mass,
        "start_m": run.start.tolist(),
        "end_m": run.pose[-1, :2].tolist(),
        "rotation_rad": float(run.pose[-1, 2]),
        "moved_mm": float(1e3 * np.linalg.norm(run.displacement)),
        "support_force_at_release_N": float(
            np.linalg.norm(run.support_force[run.record.time < run.release_time][-1])
        ),
        "palm_force_final_N": run.palm_force[-1].tolist(),
        "force_balance_N": run.object_balance()[[0, 2]].tolist(),
        "moment_balance_N_m": float(run.object_moment()[1]),
        "true_normal_drift_after_release_N": float(drift),
    }


#: Settings of ``--quick`` runs with the fixed rig: a shorter ramp and minimum hold (the
#: hold still lasts until the grasp is at rest).
QUICK_SETTINGS = SimSettings(ramp_time=1.0, settle_time=0.3)

#: The quick ramp and hold of :data:`QUICK_SETTINGS` with the placed rig's
#: :data:`~handmodel.sim.mujoco.placed.PLACED_SETTINGS` (palm down).
PLACED_QUICK_SETTINGS = dataclasses.replace(PLACED_SETTINGS, ramp_time=1.0, settle_time=0.3)


def reproduce(out, *, quick: bool = False, progress: bool | None = None) -> list[Path]:
    """``handmodel reproduce grasps``: :func:`reproduce_grasps` with the default objects
    placed by the hand (``quick``: :data:`PLACED_QUICK_SETTINGS`); returns the paths
    written."""
    reproduce_grasps(
        out, settings=PLACED_QUICK_SETTINGS if quick else None, progress=progress, verbose=True
    )
    names = ("grasps_forces.png", "grasps_postures.png", "grasps_mujoco.png", "grasps.json")
    return [Path(out) / n for n in names if (Path(out) / n).is_file()]


__all__ = [
    "PLACED_QUICK_SETTINGS",
    "QUICK_SETTINGS",
    "RIGS",
    "GraspComparison",
    "compare",
    "placement_summary",
    "plot_forces",
    "plot_postures",
    "reproduce",
    "reproduce_grasps",
    "table",
]
