"""The gripper rig with a free object: released after the ramp, held by the fingers."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

import handmodel as hm
from handmodel.estimation.object_balance import HeldObject, ObjectBalanceEstimator
from handmodel.exceptions import ParameterError
from handmodel.sim.mujoco.free_object import PALM_DOWN, FreeObjectRig
from handmodel.sim.mujoco.objects import SIDES


@pytest.fixture(scope="module")
def grasp():
    return FreeObjectRig("rigid60", 0.1).run()


def test_the_fingers_alone_hold_the_released_object(grasp):
    rec = grasp.record
    assert rec.settings.gravity == PALM_DOWN
    assert rec.at_rest
    np.testing.assert_allclose(grasp.weight, [0.0, 0.0, 0.981])
    # at rest the true contact forces on the object balance its weight
    assert np.linalg.norm(grasp.object_balance()) < 1e-5
    assert np.linalg.norm(rec.force[-1]) > 1.0  # and they are grasp forces, not zero
    assert np.linalg.norm(grasp.center - grasp.start) < 1e-3  # released, not dropped
    assert grasp.speed < 1e-5


def test_object_balance_estimate_on_the_settled_grasp(grasp):
    rec = grasp.record
    fingers = rec.fingers()
    p = rec.params
    ests = {k: hm.ContactEstimator(fingers[k], p.ligament(), p.r) for k in SIDES}
    q = {k: rec.q[-1, i] for i, k in enumerate(SIDES)}
    est = ObjectBalanceEstimator(ests, HeldObject(grasp.mass, grasp.center))
    sol = est.estimate(q, rec.f[-1], rec.settings.gravity)
    # the object's equations hold (equalities) ...
    assert np.linalg.norm(sol.object_residual[:2]) < 1e-6
    # ... but the midpoint normal forces cannot also explain the torques: the true
    # contacts carry friction, and the estimate says so
    assert not sol.consistent and not sol.valid
    assert np.all(sol.forces >= 0)


def test_bad_rig_inputs():
    with pytest.raises(ParameterError, match="mass"):
        FreeObjectRig("rigid60", 0.0)
    with pytest.raises(ParameterError, match="object"):
        FreeObjectRig(None, 0.1)
