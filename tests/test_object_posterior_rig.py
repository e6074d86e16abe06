"""On a simulated free-object grasp, the object's balance reduces the error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

import handmodel as hm
from handmodel.estimation.held_object import HeldObject
from handmodel.estimation.object_posterior import ObjectPosteriorEstimator
from handmodel.paper.grasps import compare
from handmodel.sim.mujoco.free_object import PALM_DOWN, run_free_grasp
from handmodel.sim.mujoco.objects import SIDES, GraspObject, SimSettings


@pytest.fixture(scope="module")
def off_centre():
    """A 30 mm cylinder released 2 mm off the midline, palm down: at rest the fingers
    close unequally and carry it unequally."""
    obj = GraspObject("r30 off 2 mm", 0.03, (0.002, 0.015), spacing=0.0762)
    return run_free_grasp(obj, 0.1, SimSettings(gravity=PALM_DOWN, rest_timeout=2.0))


def test_the_balance_reduces_the_error_on_an_off_centre_grasp(off_centre):
    fr = off_centre
    rec = fr.record
    assert rec.at_rest and np.linalg.norm(fr.object_balance()) < 1e-4
    last = dataclasses.replace(
        rec,
        **{
            f.name: getattr(rec, f.name)[-1:]
            for f in dataclasses.fields(rec)
            if isinstance(getattr(rec, f.name), np.ndarray)
        },
    )
    true = compare(last, method="paper").true_normal[-1].reshape(-1)
    assert abs(true[0] - true[3]) > 0.1  # the fingers' loads differ [N]
    fingers, p = rec.fingers(), rec.params
    ests = {k: hm.ContactEstimator(fingers[k], p.ligament(), p.r) for k in SIDES}
    q = {k: rec.q[-1, i] for i, k in enumerate(SIDES)}
    err, broken = {}, {}
    for balance in (False, True):
        est = ObjectPosteriorEstimator(ests, HeldObject(fr.mass, fr.center), balance=balance)
        problem = est.build(q, rec.f[-1], rec.settings.gravity)
        sol = est.solve(problem)
        err[balance] = np.linalg.norm(sol.forces - true) / np.linalg.norm(true)
        broken[balance] = np.linalg.norm(sol.balance_residual[0])
        if balance:  # with the balance, it holds
            assert bool(sol.consistent)
        else:  # the cylinder's axis from the fingers' own contacts
            center = est.contact_center(problem, sol)[0]
    assert err[True] < 0.6 * err[False]
    assert broken[True] < broken[False]  # the fingers alone break the balance more
    assert np.linalg.norm(center - fr.center) < 3e-3  # [m]
    # with that centre (3 mm deviation) instead of the simulated one
    est = ObjectPosteriorEstimator(ests, HeldObject(fr.mass, center, center_sigma=3e-3))
    sol = est.estimate(q, rec.f[-1], rec.settings.gravity)
    assert np.linalg.norm(sol.forces - true) / np.linalg.norm(true) < 0.6 * err[False]
