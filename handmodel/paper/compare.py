"""Every estimator on the same cases: one table and one figure.

Estimators (all through :class:`~handmodel.ContactEstimator`): ``pinv`` (the naive
eq. 6), ``paper`` (eq. 19), ``nnls``, ``friction_cone`` (H2), ``located`` (H1 and H2,
fewest parameters first) and ``located_sparse`` (the same with fewest contacts first).
The relaxed ones use the friction coefficient the cases were drawn with.

Cases:

* **Quasi-static** (:class:`handmodel.sim.quasistatic.QuasiStaticSolver`) on the bundled
  SoftHand finger, palm up under gravity: loads drawn at random, the solver finds the
  posture, and the estimators see only the posture, the tendon force and gravity.
  Only converged cases with no joint on a stop are kept (a stop reaction is a load the
  estimators cannot see). Three families:

  - ``paper_hypotheses``: midpoint normal forces on a random nonempty set of phalanges
    (H1*, H2* hold exactly);
  - ``single_relaxed``: one phalanx, the force anywhere on its palmar face
    (``u ~ U[0, 1]``) and inclined inside the friction cone (``gamma ~ U[-atan mu,
    atan mu]``); as many kept cases per touched phalanx (distal loads often push the
    proximal joint onto its stop, and those cases are dropped);
  - ``multi_relaxed``: the same on a random nonempty set of phalanges.

  Force magnitudes ``U[0.25, 0.75]`` N (the paper's Sec. V), tendon force
  ``U[4, 10]`` N, friction coefficient ``mu = 0.5``.
* **MuJoCo grasps** (:mod:`handmodel.sim.mujoco.placed`, when MuJoCo is installed):
  every 10th recorded sample of the paper's three cylinder grasps, each object placed by
  the closing fingers and the soft one deformable (tendon force above
  1 N, motion slow enough that the recorded balance closes to 1 % of ``|r f|``), both
  fingers, each object's samples with its own simulation's fingers (one
  :class:`Cases` per object and finger, pooled); the true force is MuJoCo's
  summed contact force on each phalanx, projected on the flexion plane, at its
  recorded point; friction coefficient 1 as in the
  simulation, and ``located`` accepts a 1 % torque residual (``fit_tolerance``).

Metrics (per family and estimator):

* relative error, eq. (21): ``|F_hat - F| / |F|`` with the in-plane force vectors of
  all phalanges stacked (normal and tangential parts; for ``pinv`` its full force);
  median, mean and 90th percentile over the cases;
* RMS force error [N]: over cases and phalanges of ``|F_hat_j - F_j|``;
* contact detection accuracy: the fraction of (case, phalanx) pairs whose contact
  state is right, a phalanx being in contact when its normal force exceeds
  :data:`CONTACT_THRESHOLD`;
* median location error: ``|u_hat - u|`` on the phalanges truly and estimatedly in
  contact, ``u`` the position on the palmar face (estimators without a location put
  the force at the paper's contact point);
* time per sample [ms]: wall-clock of build + solve for the whole family divided by its
  size, measured in the same run (compare ratios, not absolute values).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import pyplot, save_figure
from ..designs import softhand
from ..estimation.estimator import ContactEstimator
from ..estimation.problem import RelaxedDetails
from ..estimation.relaxed import phalanx_surfaces
from ..exceptions import OptionalDependencyError
from ..model.finger import Finger
from ..sim.mujoco.objects import CONTACT_THRESHOLD
from ._common import write_json, write_text
from .cases import FAMILIES, MU, Cases, grasp_cases, quasistatic_cases

__all__ = [
    "CONTACT_THRESHOLD",
    "FAMILIES",
    "MU",
    "Cases",
    "estimator_specs",
    "evaluate",
    "grasp_cases",
    "quasistatic_cases",
    "reproduce_compare",
    "run_comparison",
]


def estimator_specs(mu: float) -> dict[str, dict]:
    """``{label: ContactEstimator keyword arguments}`` of the compared estimators."""
    return {
        "pinv": {"method": "pinv"},
        "paper": {"method": "paper"},
        "nnls": {"method": "nnls"},
        "friction_cone": {"method": "friction_cone", "friction": mu},
        "located": {"method": "located", "friction": mu},
        "located_sparse": {"method": "located", "friction": mu, "criterion": "contacts"},
    }


def _pinv_vectors(finger: Finger, q: np.ndarray, res) -> np.ndarray:
    _, rotations, _ = finger.kinematics(q)
    u = np.einsum("nkij,kj->nki", rotations, finger.phalanx_directions)
    w = np.atleast_3d(res.details.wrenches).reshape(len(q), finger.m, 3)
    return w[..., 0, None] * u + w[..., 1, None] * res.directions


def _per_case(cases: Cases, label: str, kw: dict) -> dict[str, np.ndarray]:
    fg, P = cases.finger, cases.params
    kw = dict(kw)
    if "friction" in kw:
        kw["friction"] = cases.mu
    if kw.get("method") == "located":
        kw["fit_tolerance"] = cases.tolerance
    est = ContactEstimator(fg, P.ligament(), P.r, **kw)
    t0 = time.perf_counter()
    res = est.solve(est.build(cases.q, cases.f, cases.g))
    elapsed = time.perf_counter() - t0
    vec = _pinv_vectors(fg, cases.q, res) if label == "pinv" else res.vectors
    truth = cases.vectors.reshape(cases.size, -1)
    err = np.linalg.norm(vec.reshape(cases.size, -1) - truth, axis=1)
    on = res.forces > CONTACT_THRESHOLD
    true_on = cases.normal > CONTACT_THRESHOLD
    anchor = np.array([s.anchor for s in phalanx_surfaces(fg)])
    loc = (
        res.details.location
        if isinstance(res.details, RelaxedDetails)
        else np.tile(anchor, (cases.size, 1))
    )
    both = true_on & on & np.isfinite(cases.location) & np.isfinite(loc)
    forced = np.linalg.norm(truth, axis=1) > CONTACT_THRESHOLD
    single = true_on.sum(axis=1) == 1
    return {
        # the phalanx of single-contact cases (-1 otherwise), for the per-phalanx medians
        "which": np.where(single, np.argmax(cases.normal, axis=1), -1)[forced],
        # eq. (21) is undefined without force: those cases count for detection only
        "rel": (err / np.maximum(np.linalg.norm(truth, axis=1), 1e-300))[
            np.linalg.norm(truth, axis=1) > CONTACT_THRESHOLD
        ],
        "per": np.linalg.norm(vec - cases.vectors, axis=-1).ravel(),
        "match": (on == true_on).ravel(),
        "loc": np.abs(loc - cases.location)[both],
        "time": np.array([elapsed]),
    }


def evaluate(cases, specs: dict[str, dict]) -> dict[str, dict]:
    """Metrics of every estimator on one family (see the module docstring).

    Args:
        cases: A :class:`Cases`, or a list of them (e.g. one per finger) pooled.
        specs: ``{label: ContactEstimator keyword arguments}``.
    """
    group = [cases] if isinstance(cases, Cases) else list(cases)
    total = sum(c.size for c in group)
    return {
        label: _metrics([_per_case(c, label, kw) for c in group], total, group[0].finger.m)
        for label, kw in specs.items()
    }


def _metrics(parts: list[dict[str, np.ndarray]], total: int, m: int) -> dict:
    """One estimator's metrics from its :func:`_per_case` parts over ``total`` cases."""
    rel, per, match, loc, tm, which = (
        np.concatenate([p[k] for p in parts])
        for k in ("rel", "per", "match", "loc", "time", "which")
    )
    out: dict[str, Any] = {
        "relative_error_median": float(np.median(rel)),
        "relative_error_mean": float(np.mean(rel)),
        "relative_error_p90": float(np.percentile(rel, 90)),
        "relative_error_max": float(np.max(rel)),
        "rms_force_error_N": float(np.sqrt(np.mean(per**2))),
        "detection_accuracy": float(np.mean(match)),
        "location_error_median": float(np.median(loc)) if loc.size else None,
        "time_per_sample_ms": 1e3 * float(tm.sum()) / total,
    }
    if np.all(which >= 0):  # one contact per case: where the torques can see it
        out["relative_error_median_by_phalanx"] = [
            float(np.median(rel[which == k])) if np.any(which == k) else None for k in range(m)
        ]
    return out


def _table(results: dict[str, dict], sizes: dict[str, int]) -> str:
    lines = []
    for fam, rows in results.items():
        lines += [
            f"### {fam} ({sizes[fam]} cases)",
            "",
            "| estimator | rel. error median | mean | p90 | max | RMS [N] | detection "
            "| location error | ms/sample |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for label, r in rows.items():
            loc = (
                "-" if r["location_error_median"] is None else f"{r['location_error_median']:.3f}"
            )
            lines.append(
                f"| {label} | {r['relative_error_median']:.3g} | {r['relative_error_mean']:.3g} "
                f"| {r['relative_error_p90']:.3g} | {r['relative_error_max']:.2g} "
                f"| {r['rms_force_error_N']:.3g} | {r['detection_accuracy']:.3f} | {loc} "
                f"| {r['time_per_sample_ms']:.3f} |"
            )
        lines.append("")
    return "\n".join(lines)


def _plot(results: dict[str, dict], path: Path) -> Path:
    plt = pyplot("the comparison figure")
    fams = [f for f in results if f != "paper_hypotheses"]
    labels = list(next(iter(results.values())))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0))
    width = 0.8 / len(labels)
    x = np.arange(len(fams))
    for i, label in enumerate(labels):
        med = [results[f][label]["relative_error_median"] for f in fams]
        det = [results[f][label]["detection_accuracy"] for f in fams]
        axes[0].bar(x + i * width, med, width, label=label)
        axes[1].bar(x + i * width, det, width, label=label)
    for ax, title in zip(axes, ("median relative error, eq. (21)", "contact detection accuracy")):
        ax.set_xticks(x + 0.4 - width / 2)
        ax.set_xticklabels(fams, fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[1].set_ylim(0, 1.05)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=len(labels), fontsize=8)
    return save_figure(fig, path, dpi=90, rect=(0, 0.08, 1, 1))


def run_comparison(
    out, *, n_cases: int = 300, seed: int = 7, grasps: bool = True, verbose: bool = True
) -> dict:
    """Run every estimator on every family; write ``compare.json``, ``compare.md`` and
    ``compare.png`` under ``out``.

    Args:
        out: Output folder (created).
        n_cases: Cases drawn per quasi-static family.
        seed: Random seed.
        grasps: Include the MuJoCo grasps (skipped, and said so, without MuJoCo).

    Returns:
        The JSON content.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    finger = softhand.finger()
    families = {kind: [quasistatic_cases(kind, n_cases, rng, MU, finger)] for kind in FAMILIES}
    notes = []
    if grasps:
        try:
            families["mujoco_grasps"] = grasp_cases()
        except OptionalDependencyError as e:
            notes.append(f"MuJoCo grasps skipped: {e}")
    specs = estimator_specs(MU)
    results = {name: evaluate(group, specs) for name, group in families.items()}
    sizes = {name: sum(c.size for c in group) for name, group in families.items()}
    goal = _goal(results)
    data = {
        "description": __doc__.split("\n\n")[0],
        "setup": _setup(seed, n_cases, sizes),
        "notes": notes,
        "results": results,
        "goal": goal,
    }
    write_json(out / "compare.json", data)
    md = "# Estimator comparison\n\n" + _table(results, sizes)
    write_text(out / "compare.md", md)
    _plot(results, out / "compare.png")
    if verbose:
        print(md)
        for k, v in goal.items():
            print(k, v)
        print(f"wrote {out / 'compare.json'}, {out / 'compare.md'}, {out / 'compare.png'}")
    return data


def _goal(results: dict[str, dict]) -> dict:
    """Per relaxed family, the best estimator and its median error over the paper's;
    the largest error of each estimator where the paper's hypotheses hold."""
    goal: dict[str, dict[str, Any]] = {}
    for fam in ("single_relaxed", "multi_relaxed", "mujoco_grasps"):
        if fam not in results:
            continue
        rows = results[fam]
        best = min(rows, key=lambda k: rows[k]["relative_error_median"])
        goal[fam] = {
            "best": best,
            "best_over_paper_median": rows[best]["relative_error_median"]
            / rows["paper"]["relative_error_median"],
        }
    goal["paper_hypotheses_max_relative_error"] = {
        k: v["relative_error_max"] for k, v in results["paper_hypotheses"].items()
    }
    return goal


def _setup(seed: int, n_cases: int, sizes: dict[str, int]) -> dict:
    """The comparison's setup, for the JSON."""
    return {
        "finger": "bundled SoftHand finger (softhand.finger()), palm up, g = (0, 0, -9.81)",
        "friction_coefficient": MU,
        "force_magnitude_N": [0.25, 0.75],
        "tendon_force_N": [4.0, 10.0],
        "contact_threshold_N": CONTACT_THRESHOLD,
        "seed": seed,
        "cases_drawn_per_family": n_cases,
        "single_relaxed_sampling": "2 x cases drawn, equal kept cases per touched phalanx",
        "cases_kept": sizes,
        "truth": "quasi-static equilibria (handmodel.sim.quasistatic), interior only; "
        "MuJoCo grasps: every 10th quasi-static sample (balance closes to 1e-2 |r f|) of "
        "each cylinder grasp (placed by the hand; the soft one a ring of sprung pads), with "
        "that grasp's own fingers, both fingers, friction 1, "
        "located fit_tolerance 1e-2",
        "timing": "wall-clock build + solve per family divided by its size, this run",
    }


def reproduce_compare(out, *, quick: bool = False, progress: bool | None = None) -> list[Path]:
    """The ``handmodel reproduce compare`` entry: the comparison under ``out``.

    ``quick`` draws 40 cases per family and skips the MuJoCo grasps.
    """
    del progress  # the comparison has no long loop worth a bar
    run_comparison(out, n_cases=40 if quick else 300, grasps=not quick)
    out = Path(out)
    return [out / "compare.json", out / "compare.md", out / "compare.png"]
