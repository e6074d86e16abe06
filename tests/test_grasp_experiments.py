"""The three MuJoCo grasp experiments as reported: one gripper for every object, each
object a free body resting clear of the fingers and placed by their closing motion,
every reported grasp a static equilibrium (the fingers' and the object's), the object's
own balance closed, and the estimator comparison's samples taken from their own grasp.
The fixed-object rig stays available and its grasps come to rest too."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

import handmodel as hm
from handmodel.designs import softhand
from handmodel.paper.cases import grasp_cases
from handmodel.paper.compare import evaluate
from handmodel.paper.grasps import (
    PLACED_QUICK_SETTINGS,
    QUICK_SETTINGS,
    compare,
    reproduce_grasps,
)
from handmodel.sim.mujoco.deformable import PadRing, PadRingRig, placed_rig
from handmodel.sim.mujoco.objects import (
    CONTACT_THRESHOLD,
    GRASP_SPACING,
    OBJECTS,
    SIDES,
)
from handmodel.sim.mujoco.placed import PALM_FACE, PLACEMENTS, Placement, run_placed_grasp
from handmodel.sim.mujoco.rig import run_grasp

PARAMS = softhand.DEFAULTS


@pytest.fixture(scope="module")
def rigs():
    """The three grasps placed by the hand (the soft object a ring of sprung pads), run
    with the quick settings (what ``--quick`` and CI run)."""
    out = {name: placed_rig(name, PLACED_QUICK_SETTINGS) for name in OBJECTS}
    for rig in out.values():
        rig.last = rig.run()
    return out


@pytest.fixture(scope="module")
def placed(rigs):
    """The :class:`PlacedGraspRecord` of each grasp."""
    return {name: rig.last for name, rig in rigs.items()}


@pytest.fixture(scope="module")
def records(placed):
    """The grasp records of :func:`placed`."""
    return {name: run.record for name, run in placed.items()}


@pytest.fixture(scope="module")
def fixed():
    """The three grasps of the fixed-object rig, quick settings."""
    return {name: run_grasp(name, QUICK_SETTINGS) for name in OBJECTS}


def _relative_balance(rec, side: str) -> float:
    rf = np.linalg.norm(np.asarray(PARAMS.r) * rec.f[-1])
    return float(np.linalg.norm(rec.balance(side)) / rf)


@pytest.mark.parametrize("rig", ["placed", "fixed"])
@pytest.mark.parametrize("name", list(OBJECTS))
def test_every_grasp_ends_at_rest_and_in_balance(records, fixed, rig, name):
    rec = records[name] if rig == "placed" else fixed[name]
    assert rec.at_rest
    # [rad/s, m/s]: every joint of both fingers, and the object's slides and hinge
    assert rec.speed[-1] < 1e-6
    assert rec.speed[rec.time < QUICK_SETTINGS.ramp_time].max() > 1e-2  # it did move
    if rig == "placed":
        assert {"object_x", "object_z", "object_angle"} <= set(rec.joint_names)
    assert not rec.limit_active[-1]
    np.testing.assert_allclose(rec.f[-1], QUICK_SETTINGS.f_final, rtol=1e-12)
    for side in SIDES:
        # at rest nothing but the soft equality's 1e-4 rad separates MuJoCo from the model
        assert _relative_balance(rec, side) < 1e-4


@pytest.mark.parametrize("name", list(OBJECTS))
def test_the_objects_own_balance_closes(placed, name):
    """At rest the forces on the free object (phalanges, palm; the support is gone) and
    its weight m g sum to zero in the flexion plane, and so do their moments about its
    axis (its hinge is free)."""
    run = placed[name]
    weight = PLACEMENTS[name].mass * np.asarray(PLACED_QUICK_SETTINGS.gravity)
    np.testing.assert_allclose(run.weight, weight, rtol=1e-15)
    assert weight[2] > 0  # palm down: it hangs away from the palm
    # the sum rebuilt here from the record, independently of object_balance
    total = run.record.force[-1].sum(axis=(0, 1)) + run.palm_force[-1] + weight
    np.testing.assert_allclose(run.object_balance(), total, atol=1e-15)
    assert np.abs(total[[0, 2]]).max() < 1e-5 * np.linalg.norm(weight)
    assert abs(run.object_moment()[1]) < 1e-9  # [N m]
    assert not np.any(run.support_force[-1])  # withdrawn
    # the phalanges carry real forces, not just the weight
    fingers = run.record.force[-1].sum(axis=1)  # (2, 3) per finger
    assert np.all(np.linalg.norm(fingers, axis=1) > 0.25)


@pytest.mark.parametrize("name", list(OBJECTS))
def test_the_hand_places_the_object(placed, name):
    """The object rests on its support, still, until a finger touches it; the closing
    fingers then move it (the support is frictionless and only pushes along gravity),
    and the grasp ends with it elsewhere, touched on its final surface."""
    run, o = placed[name], OBJECTS[name]
    rec = run.record
    first = int(np.argmax(rec.contacts.sum(axis=(1, 2)) > 0))
    assert first > 0 and np.all(rec.contacts[:first] == 0)
    before = run.pose[:first, :2] - run.start
    assert np.abs(before[:, 0]).max() < 1e-9  # [m]: nothing pushes it sideways
    # it only settles on its support: micrometres, or the soft one's pads sinking
    assert np.abs(before[:, 1]).max() < (PadRing().travel if o.soft else 1e-5)
    # resting: the support bears its weight before the fingers arrive (the stiff
    # contact chatters by a micrometre, so the median over those samples)
    weight = np.linalg.norm(run.weight)
    resting = np.median(np.linalg.norm(run.support_force[1:first], axis=1))
    np.testing.assert_allclose(resting, weight, rtol=0.02)
    # started clear of the extended fingers (palmar faces 7 mm inside the bases)
    x0, z0 = PLACEMENTS[name].start
    assert GRASP_SPACING / 2 - 0.007 - (abs(x0) + o.radius) > 1e-4
    assert z0 - o.radius - PALM_FACE > 1e-4  # and off the palm
    # [m]: the hand moved it, from where it was when the first finger touched it
    assert np.linalg.norm(run.pose[-1, :2] - run.pose[first, :2]) > 5e-4
    end = np.array(rec.object.center)
    np.testing.assert_allclose(end, run.pose[-1, :2], atol=0)
    # every phalanx contact lies on the cylinder where it ended
    touching = np.isfinite(rec.point[-1, ..., 0])
    p = rec.point[-1][touching]
    gap = np.hypot(p[:, 0] - end[0], p[:, 2] - end[1]) - o.radius
    assert np.all(gap < 1e-9) and np.all(gap > -(3e-3 if o.soft else 1e-4)), gap


def test_the_soft_object_deforms_under_the_fingers(rigs, placed):
    """The soft cylinder is a ring of pads on radial springs: at rest each pad's spring
    balances the contact forces on it (Hooke, rebuilt here from MuJoCo's contacts), the
    pads the fingers press sink in by tenths of a millimetre to millimetres, the others
    keep their place, and the masses add up to the object's."""
    rig, run = rigs["soft60"], placed["soft60"]
    assert isinstance(rig, PadRingRig) and OBJECTS["soft60"].soft
    ring = rig.ring
    assert ring == PadRing()
    m = rig.model
    bodies = [b for b in range(m.nbody) if m.body(b).name.startswith("object_")]
    np.testing.assert_allclose(m.body_mass[bodies].sum(), run.mass, rtol=1e-12)
    travel, radius, force = rig.pad_state()
    weight = ring.pad_mass * np.asarray(PLACED_QUICK_SETTINGS.gravity)
    radial = np.einsum("kc,kc->k", force + weight, radius)  # outward [N]
    assert np.all(travel > -ring.travel + 1e-4)  # no pad on its stop
    np.testing.assert_allclose(radial, ring.stiffness * travel, atol=1e-5)
    pressed = np.linalg.norm(force, axis=1) > CONTACT_THRESHOLD
    assert pressed.sum() >= 4  # both fingers (and the palm) touch several pads
    assert travel[pressed].min() < -5e-4 and travel[pressed].max() < -1e-4  # [m]
    assert np.abs(travel[~pressed]).max() < 1e-4
    np.testing.assert_allclose(ring.damping, 2 * math.sqrt(ring.stiffness * ring.pad_mass))


def test_placed_rig_bad_inputs():
    with pytest.raises(hm.ParameterError, match="mass"):
        Placement(0.0, (0.0, 0.01))
    with pytest.raises(hm.ParameterError, match="start"):
        Placement(0.1, (0.0, float("nan")))
    with pytest.raises(hm.ParameterError, match="placement"):
        run_placed_grasp(dataclasses.replace(OBJECTS["rigid30"], name="other"))
    with pytest.raises(hm.ParameterError, match="gravity"):
        run_placed_grasp("rigid60", dataclasses.replace(PLACED_QUICK_SETTINGS, gravity=(0, 0, 0)))
    with pytest.raises(hm.ParameterError, match="pads"):
        PadRing(pads=4)
    with pytest.raises(hm.ParameterError, match="do not fit"):
        PadRingRig("soft60", ring=PadRing(travel=0.02))
    with pytest.raises(hm.ParameterError, match="rig must be"):
        reproduce_grasps("unused", rig="mount")
    with pytest.raises(hm.ParameterError, match="rig must be"):
        grasp_cases(rig="mount")


@pytest.mark.parametrize("name", list(OBJECTS))
def test_true_forces_do_not_drift_during_the_hold(placed, name):
    """Friction holds (MuJoCo's noslip solver): the true contact forces are constant
    once the force is and the support is gone, instead of creeping as a soft friction
    constraint lets them. The soft ring's pads slip and re-seat once in a while as it
    settles (a 0.17 N blip); from its last motion faster than 1e-3 on it holds too."""
    run = placed[name]
    rec = run.record
    true = compare(rec).true_normal
    hold = rec.hold & (rec.time > run.release_time)
    if OBJECTS[name].soft:
        hold &= np.arange(len(rec)) > np.flatnonzero(rec.speed > 1e-3).max()
        assert hold.sum() >= 5
    else:
        assert hold.sum() >= 20
    scale = true[-1].max()
    assert scale > 0.5  # [N]: a real grasp
    assert np.abs(true[hold] - true[-1]).max() < 0.02 * scale
    late = (rec.time >= rec.time[-1] - 0.1) & (rec.speed < 1e-5)  # nearly at rest
    assert late.sum() >= 3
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


def test_grasp_cases_come_from_their_own_grasp(placed, records):
    """Each object's samples: its own gripper's fingers, postures recorded in its own
    grasp, and contact points on its own cylinder's surface where it was at that sample."""
    every = 10
    cases = grasp_cases(every=every, settings=PLACED_QUICK_SETTINGS)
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
        centre = np.empty((c.size, 2))
        for k, q in enumerate(c.q):
            dist = np.abs(recorded - q).max(axis=1)
            assert dist.min() == 0.0
            centre[k] = placed[c.source].pose[every * int(dist.argmin()), :2]
        assert c.size == sum(
            1 for t in range(0, len(rec), every) if rec.f[t] >= 1.0 and _closes(rec, s_i, t)
        )
        # contacts lie on this object's surface: radius 15 or 30 mm, minus penetration
        touching = c.normal > CONTACT_THRESHOLD
        assert touching.any()
        p = c.points[touching]
        at = np.broadcast_to(centre[:, None], (*touching.shape, 2))[touching]
        gap = np.hypot(p[:, 0] - at[:, 0], p[:, 2] - at[:, 1]) - o.radius
        depth = 3e-3 if o.soft else 1e-4  # [m]: soft contact sinks in, rigid barely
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
