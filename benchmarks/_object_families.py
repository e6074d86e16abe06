"""Grasp families of ``bench_free_object.py``: the joint posterior with and without the
object's balance (see that script's docstring)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import handmodel as hm
from handmodel import modelfile
from handmodel.description import urdf
from handmodel.designs import softhand, softhand_hand
from handmodel.estimation.held_object import HeldObject
from handmodel.estimation.object_posterior import ObjectPosteriorEstimator
from handmodel.exceptions import ParameterError, SolverError
from handmodel.paper.grasps import compare
from handmodel.sim.held_contacts import balanced_contacts
from handmodel.sim.mujoco.free_object import PALM_DOWN, run_free_grasp
from handmodel.sim.mujoco.objects import GRIPPER_URDF, SIDES, GraspObject, SimSettings
from handmodel.sim.mujoco.record import gripper_fingers

THRESHOLD = 0.05  # a phalanx touches above this normal force [N]
SETTINGS = SimSettings(gravity=PALM_DOWN, rest_timeout=2.0)
NOISE = 3e-4  # torque noise of the synthetic grasps [N m]
#: The estimators compared: (label, ObjectPosteriorEstimator options).
VARIANTS = (
    ("without", {"balance": False}),
    ("with", {}),
    ("forces only", {"moments": False}),
    ("sharp", {"ratio_std": 0.0, "location_std": 0.0}),
    ("pose", {"center_from_contacts": True}),
)
#: Deviation given to a centre found from the contacts [m].
CENTER_SIGMA = 3e-3


@dataclasses.dataclass(frozen=True)
class Case:
    """One grasp: the estimators' input and the true normal forces."""

    estimators: dict
    problems: dict  # {finger: EstimationProblem} with the torques to explain
    q: dict
    f: float
    g: np.ndarray
    mass: float
    center: np.ndarray
    true: np.ndarray
    plane_normal: tuple | None


def _last(rec):
    per_sample = [
        f.name for f in dataclasses.fields(rec) if isinstance(getattr(rec, f.name), np.ndarray)
    ]
    return dataclasses.replace(rec, **{k: getattr(rec, k)[-1:] for k in per_sample})


def mujoco_cases(offsets, quick: bool) -> tuple[list[Case], int]:
    """MuJoCo free-object grasps at rest, and the number tried."""
    spec = [
        (r, dx, zf, m)
        for r in (0.025, 0.03, 0.035)
        for dx in offsets
        for zf in (0.5, 0.8)
        for m in (0.1, 0.2)
    ]
    if quick:  # one case that comes to rest
        spec = [(0.03, offsets[len(offsets) // 2], 0.5, 0.1)]
    out = []
    for r, dx, zf, m in spec:
        obj = GraspObject(f"r{r} dx{dx}", r, (dx, zf * r), spacing=2 * r + 0.0162)
        fr = run_free_grasp(obj, m, SETTINGS)
        rec = fr.record
        if not rec.at_rest:
            continue
        true = compare(_last(rec), method="paper").true_normal[-1].reshape(-1)
        fingers, p = rec.fingers(), rec.params
        ests = {k: hm.ContactEstimator(fingers[k], p.ligament(), p.r) for k in SIDES}
        q = {k: rec.q[-1, i] for i, k in enumerate(SIDES)}
        g = np.asarray(rec.settings.gravity, float)
        problems = {k: ests[k].build(q[k], rec.f[-1], g) for k in SIDES}
        out.append(Case(ests, problems, q, rec.f[-1], g, m, fr.center, true, (0.0, 1.0, 0.0)))
    return out, len(spec)


def model_cases(ests, q_range, g, mass, n, seed, *, touch=0.6, plane_normal=None):
    """Synthetic balanced grasps through the model at random postures."""
    rng = np.random.default_rng(seed)
    out, tried = [], 0
    while len(out) < n and tried < 50 * n:
        tried += 1
        q = {k: rng.uniform(*q_range, e.finger.n) for k, e in ests.items()}
        try:
            gr = balanced_contacts(
                ests, q, g, mass, rng, touch=touch, mu=0.5, noise_std=NOISE,
                plane_normal=plane_normal, tries=50,
            )  # fmt: skip
        except SolverError:
            continue  # these postures cannot hold the object
        out.append(Case(ests, gr.problems, q, 1.0, g, mass, gr.center, gr.normal, plane_normal))
    return out, tried


def evaluate(case: Case, options: dict):
    """(estimate, seconds) of one variant on one case. ``center_from_contacts``: the
    centre from the fingers' own estimate's contacts
    (:meth:`ObjectPosteriorEstimator.contact_center`), given ``CENTER_SIGMA``; where
    they do not locate one, the force rows only."""
    kw = dict(options)
    pose = kw.pop("center_from_contacts", False)
    if case.plane_normal is None:
        kw["plane_normal"] = None
    t = time.perf_counter()
    held = HeldObject(case.mass, case.center)
    if pose:
        alone = ObjectPosteriorEstimator(case.estimators, held, balance=False, **kw)
        prob = dataclasses.replace(alone.build(case.q, case.f, case.g), fingers=case.problems)
        try:
            center = alone.contact_center(prob, alone.solve(prob))[0]
            held = HeldObject(case.mass, center, center_sigma=CENTER_SIGMA)
        except ParameterError:
            kw["moments"] = False
    est = ObjectPosteriorEstimator(case.estimators, held, **kw)
    prob = dataclasses.replace(est.build(case.q, case.f, case.g), fingers=case.problems)
    sol = est.solve(prob)
    return sol, time.perf_counter() - t


def families(quick: bool):
    """``[(family, cases, tried)]``."""
    n = 3 if quick else 40
    P = softhand.DEFAULTS
    grip = gripper_fingers(urdf.load(GRIPPER_URDF))
    g_ests = {k: hm.ContactEstimator(f, P.ligament(), P.r) for k, f in grip.items()}
    hand = modelfile.load(softhand_hand.BUNDLED_MODEL).hand_estimator()
    h_ests = {k: hand.estimators[k] for k in ("thumb", "index", "middle")}
    down, side = np.array(PALM_DOWN), np.array([0.0, 9.81, 0.0])
    planar = (0.0, 1.0, 0.0)
    out = []
    for name, offsets in (
        ("MuJoCo, centred", (0.0,)),
        ("MuJoCo, off-centre", (0.001, 0.002, 0.003)),
    ):
        cases, tried = mujoco_cases(offsets, quick)
        out.append((name, cases, tried))
    for name, mass, touch, seed in (
        ("model, gripper, light (0.05 kg)", 0.05, 0.6, 1),
        ("model, gripper, heavy (0.5 kg)", 0.5, 0.6, 2),
        ("model, gripper, all touching", 0.2, 1.0, 3),
    ):
        cases, tried = model_cases(
            g_ests, (0.15, 0.6), down, mass, n, seed, touch=touch, plane_normal=planar
        )
        out.append((name, cases, tried))
    cases, tried = model_cases(h_ests, (0.2, 1.0), side, 0.1, n, 4)
    out.append(("model, hand 3 fingers (3D)", cases, tried))
    return out


def families_table(quick: bool) -> None:
    """Print the per-family table (median relative error, ratio, detection)."""
    t0 = time.perf_counter()
    rows, seconds, samples = [], 0.0, 0
    for name, cases, tried in families(quick):
        err = {v: [] for v, _ in VARIANTS}
        det = {v: [] for v, _ in VARIANTS}
        cons = {v: [] for v, _ in VARIANTS}
        for c in cases:
            for v, opts in VARIANTS:
                sol, dt = evaluate(c, opts)
                if v == "with":  # the speed of the default estimator
                    seconds, samples = seconds + dt, samples + 1
                err[v].append(np.linalg.norm(sol.forces - c.true) / np.linalg.norm(c.true))
                det[v].extend((sol.forces > THRESHOLD) == (c.true > THRESHOLD))
                cons[v].append(bool(sol.consistent))
        rows.append((name, len(cases), tried, err, det, cons))
    took = time.perf_counter() - t0
    print(f"free object, joint posterior with and without its balance ({took:.0f} s)")
    head = (
        f"{'family':<34}{'cases':>9}{'without':>9}{'with':>8}{'ratio':>7}{'forces':>8}{'sharp':>7}{'pose':>7}"
        f"{'improved':>10}{'det. w/o':>9}{'det. with':>10}{'cons. w/o':>10}{'cons. with':>11}"
    )
    print(head)
    for name, n, tried, err, det, cons in rows:
        if not n:
            print(f"{name:<34}{f'0/{tried}':>9}")
            continue
        a, b, c, d, e = (np.median(err[v]) for v, _ in VARIANTS)
        better = np.mean(np.array(err["with"]) < np.array(err["without"]))
        print(
            f"{name:<34}{f'{n}/{tried}':>9}{a:>9.3f}{b:>8.3f}{b / a:>7.2f}"
            f"{c:>8.3f}{d:>7.3f}{e:>7.3f}"
            f"{better:>10.2f}{np.mean(det['without']):>9.3f}{np.mean(det['with']):>10.3f}"
            f"{np.mean(cons['without']):>10.2f}{np.mean(cons['with']):>11.2f}"
        )
    print(
        "without: each finger's own auto posterior; with: + the object's balance (known mass "
        "and centre); forces: + its force equations only (pose unknown); sharp: + the "
        "balance without the candidates' own error (ratio_std = location_std = 0); pose: + "
        "the balance, the centre from the fingers' own contacts (3 mm); ratio: with / "
        "without; improved: cases with a smaller error with the balance; cases: kept / "
        "tried (MuJoCo: at rest; model: postures that can hold the object)"
    )
    print(
        f"joint posterior speed: {samples / max(seconds, 1e-9):.1f} samples/s (one grasp a sample)"
    )
    print(
        "rerun: .venv/bin/python benchmarks/bench_free_object.py" + (" --quick" if quick else "")
    )
