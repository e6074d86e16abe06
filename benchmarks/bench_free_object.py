"""A free object held by several fingers: how much the object's balance reduces the error.

**Default: per grasp family**, the joint posterior over every finger's contact
explanations (:class:`handmodel.estimation.object_posterior.ObjectPosteriorEstimator`,
the ``"auto"`` model of each finger with its shipped or uninformative prior) with the
object's balance (known mass and centre of mass; and with the force equations only,
the pose unknown) against the same posterior without it (``balance=False``: each
finger's own ``auto`` posterior). Families:

* ``MuJoCo, centred``: the gripper rig with the cylinder on a free joint
  (:mod:`handmodel.sim.mujoco.free_object`), released palm down (gravity ``+z`` in the
  palm frame) and held until at rest; radius 25-35 mm, axis at 0.5 or 0.8 radius above
  the finger bases, midway between the fingers, 0.1 or 0.2 kg, friction 1;
* ``MuJoCo, off-centre``: the same, the axis 1-3 mm off the midline (the fingers close
  unequally); the cases that do not come to rest are left out (counted);
* ``model, gripper ...``: synthetic grasps through the model
  (:func:`handmodel.sim.held_contacts.balanced_contacts`): random postures of the two
  gripper fingers, each phalanx touching with probability 0.6 (``all touching``: 1),
  contacts anywhere on the palmar segments (``u ~ U[0.1, 0.9]``), tangential ratios
  ``~ U[-0.5, 0.5]``, forces that hold a 0.05 kg (``light``), 0.5 kg (``heavy``) or
  0.2 kg object exactly, torque noise 3e-4 N m; palm down;
* ``model, hand 3 fingers``: the same on the bundled five-finger hand's thumb, index and
  middle fingers (3D: six balance equations), gravity ``+y`` in the palm frame.

**``--least-squares``**: the earlier table on 36 centred MuJoCo grasps (radius 20-35 mm,
0.05-0.2 kg): each finger alone (``paper``, ``located``, ``friction_cone``) and the
non-negative least squares of :class:`handmodel.estimation.object_balance.ObjectBalanceEstimator`:

* each finger alone: ``paper``, ``located`` (default options, and with
  ``criterion="contacts"``, ``friction=1``, the best relaxed setting of
  ``benchmarks/bench_auto.py``), ``friction_cone`` with ``friction=1`` (the simulated
  coefficient);
* ``paper + object``: the paper's contact model (one midpoint normal force per phalanx)
  with the object's balance (known mass, its simulated centre of mass) as equalities;
* ``paper + object forces``: the same without the moment equation;
* ``paper + object (loose)``: the object's rows weighted by a 20 % mass and 5 mm centre
  uncertainty against 1 mN m of torque noise;
* ``friction + object``: each phalanx's force in a friction cone (``mu`` = 1, the
  simulated coefficient, and 0.5, a wrong one) at the paper's point on its palmar
  surface, with the object's balance (known mass and centre) and a 1 N prior on the
  tangential forces.

Metrics: median over the cases of eq. (21), ``|est - true| / |true|`` over the six
normal forces of the grasp (true: MuJoCo's contact force on each phalanx projected on its
palmar normal); detection: the fraction of (case, phalanx) pairs whose contact state
(normal force above 0.05 N) is right; consistent: the fraction of cases the estimator
calls valid (per finger) or consistent (with the object; for the posterior: the
balance's chi-squared test of ``ObjectPosteriorEstimate.consistent``). Rerun:

    .venv/bin/python benchmarks/bench_free_object.py [--quick] [--least-squares]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np
from _object_families import families_table

import handmodel as hm
from handmodel.estimation.object_balance import HeldObject, ObjectBalanceEstimator
from handmodel.paper.grasps import compare
from handmodel.sim.mujoco.free_object import PALM_DOWN, run_free_grasp
from handmodel.sim.mujoco.objects import SIDES, GraspObject, SimSettings

THRESHOLD = 0.05
#: Palm down; a grasp not at rest 2 s after the minimum hold is left out.
SETTINGS = SimSettings(gravity=PALM_DOWN, rest_timeout=2.0)


def cases(quick: bool) -> list[tuple[GraspObject, float]]:
    """(object, mass [kg]) pairs: rigid cylinders of radius 20-35 mm, each on a gripper
    whose extended fingers clear it by 1.1 mm on each side (as the paper's 60 mm
    cylinders on :data:`~handmodel.sim.mujoco.objects.GRASP_SPACING`), its axis at 0.3,
    0.5 or 0.8 radius above the finger bases."""
    objs = [
        GraspObject(f"r{round(1e3 * r)}mm z{zf:g}r", r, (0.0, zf * r), spacing=2 * r + 0.0162)
        for r in (0.020, 0.025, 0.030, 0.035)
        for zf in (0.3, 0.5, 0.8)
    ]
    masses = (0.05, 0.1, 0.2)
    if quick:
        objs, masses = objs[7:8], (0.1,)
    return [(o, m) for o in objs for m in masses]


PER_FINGER = {
    "paper": {"method": "paper"},
    "located": {"method": "located"},
    "located (contacts, mu=1)": {
        "method": "located",
        "friction": 1.0,
        "criterion": "contacts",
        "fit_tolerance": 1e-2,
    },
    "friction_cone (mu=1)": {"method": "friction_cone", "friction": 1.0},
}


def last_sample(rec):
    """The record cut to its last sample (the grasp at rest)."""
    per_sample = [
        f.name for f in dataclasses.fields(rec) if isinstance(getattr(rec, f.name), np.ndarray)
    ]
    return dataclasses.replace(rec, **{k: getattr(rec, k)[-1:] for k in per_sample})


def estimates(fr) -> tuple[dict[str, tuple[np.ndarray, bool]], np.ndarray]:
    """``{estimator: (six normal forces [N], valid or consistent)}`` on the last sample,
    and the six true normal forces [N]."""
    rec = fr.record
    true = compare(last_sample(rec), method="paper").true_normal[-1].reshape(-1)
    fingers = rec.fingers()
    p = rec.params
    q = {k: rec.q[-1, i] for i, k in enumerate(SIDES)}
    f, g = rec.f[-1], rec.settings.gravity
    out = {}
    for name, spec in PER_FINGER.items():
        ests = {k: hm.ContactEstimator(fingers[k], p.ligament(), p.r, **spec) for k in SIDES}
        res = [ests[k].estimate(q[k], f, g) for k in SIDES]
        out[name] = (np.concatenate([r.forces for r in res]), all(bool(r.valid) for r in res))
    ests = {k: hm.ContactEstimator(fingers[k], p.ligament(), p.r) for k in SIDES}
    known = HeldObject(fr.mass, fr.center)
    loose = HeldObject(fr.mass, fr.center, mass_sigma=0.2 * fr.mass, center_sigma=5e-3)
    variants = {
        "paper + object": (known, {}),
        "paper + object forces": (known, {"moments": False}),
        "paper + object (loose)": (loose, {}),
        "friction + object (mu=1)": (known, {"friction": 1.0}),
        "friction + object forces (mu=1)": (known, {"friction": 1.0, "moments": False}),
        "friction + object (mu=0.5)": (known, {"friction": 0.5}),
    }
    for name, (held, kw) in variants.items():
        sol = ObjectBalanceEstimator(ests, held, **kw).estimate(q, f, g)
        out[name] = (sol.forces, bool(sol.consistent))
    return out, true


def least_squares(quick: bool) -> None:
    """The earlier table: per-finger estimators and the least-squares object balance."""
    rel: dict[str, list[float]] = {}
    det: dict[str, list[bool]] = {}
    cons: dict[str, list[bool]] = {}
    skipped, balance = [], []
    t0 = time.perf_counter()
    todo = cases(quick)
    for obj, mass in todo:
        fr = run_free_grasp(obj, mass, SETTINGS)
        rec = fr.record
        if not rec.at_rest:
            skipped.append(
                f"{obj.name} {mass:g} kg (not at rest: joint speed {rec.speed[-1]:.1e} "
                f"rad/s after the hold, centre moved "
                f"{1e3 * np.linalg.norm(fr.center - fr.start):.1f} mm)"
            )
            continue
        balance.append(float(np.linalg.norm(fr.object_balance())))
        out, true = estimates(fr)
        for name, (est, ok) in out.items():
            rel.setdefault(name, []).append(np.linalg.norm(est - true) / np.linalg.norm(true))
            det.setdefault(name, []).extend((est > THRESHOLD) == (true > THRESHOLD))
            cons.setdefault(name, []).append(ok)
    took = time.perf_counter() - t0
    n = len(balance)
    print(
        f"free object in the SoftHand gripper, palm down: {n} of {len(todo)} cases at rest "
        f"({took:.0f} s)"
    )
    for s in skipped:
        print(f"  left out: {s}")
    if n:
        print(f"true contact forces + weight at rest: at most {max(balance):.1e} N")
        print(f"{'estimator':<34}{'median rel. err':>16}{'detection':>11}{'valid/consistent':>18}")
        for name in rel:
            print(
                f"{name:<34}{np.median(rel[name]):>16.3f}{np.mean(det[name]):>11.3f}"
                f"{np.mean(cons[name]):>18.2f}"
            )
    print(
        "rerun: .venv/bin/python benchmarks/bench_free_object.py --least-squares"
        + (" --quick" if quick else "")
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few cases per family")
    ap.add_argument("--least-squares", action="store_true", help="the earlier least-squares table")
    args = ap.parse_args(argv)
    if args.least_squares:
        least_squares(args.quick)
    else:
        families_table(args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
