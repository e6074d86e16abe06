"""Every estimator on one load the paper's hypotheses do not cover.

The bundled SoftHand finger (palm up, tendon 8 N) is pushed by an object on its distal
phalanx, 80 % of the way to the tip, with a force inclined 20 degrees inside a friction
cone of mu = 0.5. The quasi-static solver finds the posture; the estimators see only
the posture, the tendon force and gravity. Then the same estimate with error bars from
joint-angle, tendon-force and stiffness noise, and the paper's estimate (its proximal
force clipped to zero) with error bars through the clip: the closed form beside 4000
draws of the whole estimator.

Run:  .venv/bin/python examples/compare_estimators.py
The full comparison (table + figure): handmodel reproduce compare --out DIR
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation import RelaxedDetails
from handmodel.sim import Loads, QuasiStaticSolver

MU = 0.5
finger = softhand.finger()
params = softhand.DEFAULTS
g = (0.0, 0.0, -9.81)

# the load: on the distal phalanx's palmar face (from its collision box) at u = 0.8
surface = hm.ContactEstimator(finger, params.ligament(), params.r).surfaces[2]
gamma, F = math.radians(20.0), 0.5
normal = np.array([0.0, 0.0, F * math.cos(gamma)])
tangential = np.array([0.0, 0.0, F * math.sin(gamma)])
points = np.array([c.point for c in finger.contacts])
points[2] = surface.point(0.8)
loads = Loads.from_contact_forces(finger, normal, tangential, point=points)
eq = QuasiStaticSolver(finger, params.ligament(), params.r).equilibrium(8.0, loads, g)
q = eq.q
print("relative joint angles [deg]:", np.round(np.degrees(finger.relative_angles(q)), 2))
print(f"true: distal normal {normal[2]:.4f} N, tangential {tangential[2]:.4f} N, u = 0.80\n")

methods = {
    "paper": {"method": "paper"},
    "nnls": {"method": "nnls"},
    "friction_cone": {"method": "friction_cone", "friction": MU},
    "located": {"method": "located", "friction": MU},
    "located (fewest contacts)": {"method": "located", "friction": MU, "criterion": "contacts"},
}
print(f"{'estimator':27s} {'normal [N] per phalanx':>26s} {'distal t [N]':>13s} {'u':>6s}")
for label, kw in methods.items():
    est = hm.ContactEstimator(finger, params.ligament(), params.r, **kw)
    res = est.estimate(q, 8.0, g)
    relaxed = res.details if isinstance(res.details, RelaxedDetails) else None
    t = "-" if relaxed is None else f"{relaxed.tangential[2]:.4f}"
    u = "-" if relaxed is None else f"{relaxed.location[2]:.3f}"
    print(f"{label:27s} {np.array2string(res.forces, precision=4):>26s} {t:>13s} {u:>6s}")

noise = hm.Noise(q=math.radians(0.5) / 2, f=0.1, parameters={"k": 0.05 * np.asarray(params.k)})
est = hm.ContactEstimator(finger, params.ligament(), params.r, method="located", friction=MU)
res = est.estimate(q, 8.0, g, noise=noise)
print("\nlocated with noise (0.5 deg per joint, 0.1 N tendon, 5 % stiffness):")
for name, f, s, held in zip(finger.phalanges, res.forces, res.std, res.uncertainty.unresolved):
    note = "  (held at zero by the detected contact model: sample to resolve)" if held else ""
    print(f"  {name:32s} {f:.4f} +- {s:.4f} N{note}")

# the paper's estimate clips the proximal force to zero: its error bars through the clip
# (closed form, rectified Gaussian) beside a Monte Carlo of the whole estimator
paper = hm.ContactEstimator(finger, params.ligament(), params.r)
closed = paper.estimate(q, 8.0, g, noise=noise).uncertainty
sampled = paper.estimate(
    q, 8.0, g, noise=dataclasses.replace(noise, samples=4000, seed=0)
).uncertainty
raw = np.array2string(paper.estimate(q, 8.0, g).raw, precision=3)
print(f"\npaper with the same noise: raw {raw} N")
print(f"  (std of raw {np.array2string(closed.raw_std, precision=3)}); mean, std, bias [N]:")
print(f"  {'':32s} {'closed form':>24s}   {'4000 draws':>24s}")
for k, name in enumerate(finger.phalanges):
    c = f"{closed.mean[k]:.3f} {closed.std[k]:.3f} {closed.bias[k]:+.3f}"
    s = f"{sampled.mean[k]:.3f} {sampled.std[k]:.3f} {sampled.bias[k]:+.3f}"
    print(f"  {name:32s} {c:>24s}   {s:>24s}")
