"""The three MuJoCo grasp experiments as reported: one gripper for every object, the
fingers closing onto an object held clear of them, every reported grasp a static
equilibrium, and the estimator comparison's samples taken from their own grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

import handmodel as hm
from handmodel.designs import softhand
from handmodel.paper.cases import grasp_cases
from handmodel.paper.compare import evaluate
from handmodel.paper.grasps import QUICK_SETTINGS, compare
from handmodel.sim.mujoco.objects import (
    CONTACT_THRESHOLD,
    GRASP_SPACING,
    OBJECTS,
    SIDES,
)
from handmodel.sim.mujoco.rig import run_grasp

PARAMS = softhand.DEFAULTS


@pytest.fixture(scope="module")
def records():
    """The three grasps with the quick settings (what ``--quick`` and CI run)."""
    return {name: run_grasp(name, QUICK_SETTINGS) for name in OBJECTS}


def _relative_balance(rec, side: str) -> float:
    rf = np.linalg.norm(np.asarray(PARAMS.r) * rec.f[-1])
    return float(np.linalg.norm(rec.balance(side)) / rf)


@pytest.mark.parametrize("name", list(OBJECTS))
def test_every_grasp_ends_at_rest_and_in_balance(records, name):
    rec = records[name]
    assert rec.at_rest
    assert rec.speed[-1] < 1e-6  # [rad/s], every joint of both fingers
    assert rec.speed[rec.time < QUICK_SETTINGS.ramp_time].max() > 1e-2  # it did move
    assert not rec.limit_active[-1]
    np.testing.assert_allclose(rec.f[-1], QUICK_SETTINGS.f_final, rtol=1e-12)
    for side in SIDES:
        # at rest nothing but the soft equality's 1e-4 rad separates MuJoCo from the model
        assert _relative_balance(rec, side) < 1e-4


@pytest.mark.parametrize("name", list(OBJECTS))
def test_true_forces_do_not_drift_during_the_hold(records, name):
    """Friction holds (MuJoCo's noslip solver): the true contact forces are constant
    once the force is, instead of creeping as a soft friction constraint lets them."""
    rec = records[name]
    true = compare(rec).true_normal
    hold = rec.hold
    assert hold.sum() >= 20
    scale = true[-1].max()
    assert scale > 0.5  # [N]: a real grasp
    assert np.abs(true[hold] - true[-1]).max() < 0.02 * scale
    late = rec.time >= rec.time[-1] - 0.1
    assert np.abs(true[late] - true[-1]).max() < 1e-4 * scale


def test_one_gripper_closes_onto_every_object(records):
    """The same gripper (finger bases GRASP_SPACING apart) for every object; the object
    is clear of the extended fingers and the closing fingers come to it; the proximal
    joints end well away from their stops (a wedged object left them within 1.3 deg)."""
    urdfs = {rec.urdf for rec in records.values()}
    assert len(urdfs) == 1
    for name, rec in records.items():
        fingers = rec.fingers()
        for sign, side in ((-1.0, "left"), (1.0, "right")):
            origins, _, _ = fingers[side].kinematics(np.zeros(3))
            # extended, the proximal phalanx stands on the finger base, D above it
            np.testing.assert_allclose(origins[0, 0, 0], sign * GRASP_SPACING / 2, atol=1e-12)
        o = OBJECTS[name]
        # extended palmar faces (half the 14 mm thickness inside the bases) clear the object
        assert GRASP_SPACING / 2 - 0.007 - o.radius > 1e-3
        assert np.all(rec.contacts[0] == 0) and not np.any(rec.force[0])
        assert np.any(np.linalg.norm(rec.force[-1], axis=-1) > 0.5)
        # the margin, rederived from the URDF's limits: relative angle 2 h in [0, pi/2]
        q = rec.q[-1]
        expected = 2 * np.minimum(q - 0.0, math.pi / 4 - q)
        np.testing.assert_allclose(rec.limit_margin(), expected, atol=1e-9)
        assert np.all(np.degrees(expected[:, 0]) > 5.0), name


def test_grasp_cases_come_from_their_own_grasp(records):
    """Each object's samples: its own gripper's fingers, postures recorded in its own
    grasp, and contact points on its own cylinder's surface."""
    every = 10
    cases = grasp_cases(every=every, settings=QUICK_SETTINGS)
    assert [(c.source, c.finger.name) for c in cases] == [
        (name, side) for name in OBJECTS for side in SIDES
    ]
    for c in cases:
        rec, o = records[c.source], OBJECTS[c.source]
        s_i = SIDES.index(c.finger.name)
        origins, _, _ = c.finger.kinematics(np.zeros(3))
        assert abs(abs(origins[0, 0, 0]) - GRASP_SPACING / 2) < 1e-12
        # every posture is one of that grasp's samples (the simulation is deterministic)
        recorded = rec.q[::every, s_i]
        for q in c.q:
            assert np.min(np.abs(recorded - q).max(axis=1)) == 0.0
        assert c.size == sum(
            1 for t in range(0, len(rec), every) if rec.f[t] >= 1.0 and _closes(rec, s_i, t)
        )
        # contacts lie on this object's surface: radius 15 or 30 mm, minus penetration
        touching = c.normal > CONTACT_THRESHOLD
        assert touching.any()
        p = c.points[touching]
        gap = np.hypot(p[:, 0] - o.center[0], p[:, 2] - o.center[1]) - o.radius
        depth = 2e-3 if o.soft else 1e-4  # [m]: soft contact sinks in, rigid barely
        assert np.all(gap < 1e-9) and np.all(gap > -depth), (c.source, gap.min(), gap.max())
        if o.soft:  # not the rigid 60 mm one, of the same size
            assert gap.min() < -1e-4
    # the comparison pools the six families; the paper's eq. (21) error, rederived
    res = evaluate(cases, {"paper": {"method": "paper"}})["paper"]
    rel = []
    for c in cases:
        est = hm.ContactEstimator(c.finger, PARAMS.ligament(), PARAMS.r).estimate(c.q, c.f, c.g)
        vec = est.forces[..., None] * c.finger.contact_directions(c.q)
        truth = c.vectors.reshape(c.size, -1)
        norm = np.linalg.norm(truth, axis=1)
        err = np.linalg.norm(vec.reshape(c.size, -1) - truth, axis=1)
        forced = norm > CONTACT_THRESHOLD
        rel.append(err[forced] / norm[forced])
    np.testing.assert_allclose(res["relative_error_median"], np.median(np.concatenate(rel)))
    assert 0.0 < res["detection_accuracy"] <= 1.0


def _closes(rec, s_i: int, t: int) -> bool:
    rf = np.linalg.norm(np.asarray(PARAMS.r) * rec.f[t])
    return bool(np.linalg.norm(rec.balance(SIDES[s_i], sample=t)) <= 1e-2 * rf)
