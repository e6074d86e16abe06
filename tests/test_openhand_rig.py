"""The OpenHand-style pin-joint gripper in the MuJoCo rig: the rig takes the design's
moment arms and elastic field (its model file's ``linear_spring``), builds no equality
without ``<mimic>``, settles the free closure on the springs' equilibrium and closes the
library's balance with MuJoCo's true contact forces at rest."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel._data import bundled
from handmodel.designs import gripper, linkage_finger_urdf, openhand_finger_urdf
from handmodel.terms.elastic import LinearSpring

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

from handmodel.sim.grippers import GRIPPERS, Actuation, gripper_design  # noqa: E402
from handmodel.sim.mujoco.objects import SIDES, GraspObject, SimSettings  # noqa: E402
from handmodel.sim.mujoco.record import gripper_fingers  # noqa: E402
from handmodel.sim.mujoco.rig import GripperRig  # noqa: E402

MODEL = bundled("openhand_finger.toml")


@pytest.fixture(scope="module")
def urdf_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("openhand") / "gripper.urdf"
    path.write_text(gripper.openhand_gripper_urdf())
    return path


@pytest.fixture(scope="module")
def actuation():
    return gripper_design("openhand").actuation()


def test_actuation_is_the_model_files(actuation):
    """The design's springs and moment arms are its model file's (the rig and the
    estimator loading the model file use one model)."""
    mf = hm.modelfile.load(MODEL)
    field = mf.elastic()
    assert actuation.r == tuple(mf.r) == (0.010, 0.008)
    assert isinstance(actuation.ligament(), LinearSpring) and isinstance(field, LinearSpring)
    np.testing.assert_array_equal(actuation.ligament().k, field.k)
    np.testing.assert_array_equal(actuation.ligament().q0, field.q0)
    finger = gripper_design("openhand").finger()
    assert finger.phalanges == mf.finger().phalanges
    np.testing.assert_array_equal(finger.phalanx_lengths, mf.finger().phalanx_lengths)
    with pytest.raises(hm.ParameterError, match="one per moment arm"):
        Actuation((0.01, 0.008, 0.006), LinearSpring([0.1, 0.1]))
    with pytest.raises(hm.ParameterError, match="finite moment arms"):
        Actuation((np.nan, 0.01), LinearSpring([0.1, 0.1]))
    with pytest.raises(hm.ParameterError, match="choose one of softhand"):
        gripper_design("barrett")


def test_openhand_gripper_fingers_are_the_openhand_finger(urdf_path):
    """Each side of the gripper is ``urdf/openhand_finger.urdf`` on a mount: the same
    phalanges, lengths, masses and reduced Jacobian as the shipped finger."""
    own = gripper_design("openhand").finger()
    shipped = hm.Finger.from_description(
        hm.description.load(openhand_finger_urdf(), from_string=True)
    )
    fingers = gripper_fingers(hm.description.load(urdf_path))
    q = np.array([0.4, 0.7])
    for fg in fingers.values():
        assert fg.n == fg.m == 2
        np.testing.assert_allclose(fg.phalanx_lengths, own.phalanx_lengths)
        np.testing.assert_allclose(fg.masses, shipped.masses, rtol=1e-12)
        np.testing.assert_allclose(
            fg.reduced_jacobian(q), own.reduced_jacobian(q), rtol=1e-12, atol=1e-15
        )
    assert (bundled("openhand_finger.urdf")).read_text() == openhand_finger_urdf()


def test_rig_drives_pin_joints_with_the_designs_arms_and_springs(urdf_path, actuation, rng):
    """No equality (the URDF has no ``<mimic>``); the tendon's generalised force per
    newton is ``r`` on each joint; the applied field is ``-E(q)`` of the model file's
    springs, ``-k (q - q0)``."""
    rig = GripperRig(None, SimSettings(), actuation, urdf_path=urdf_path)
    m, d = rig.model, rig.data
    assert m.neq == 0 and rig._qadr["left"].shape == (2, 1)
    q = rng.uniform(0.1, 1.2, size=(2, 2))
    for s_i, side in enumerate(SIDES):
        d.qpos[rig._qadr[side][:, 0]] = q[s_i]
    mujoco.mj_forward(m, d)
    moment = np.zeros(m.nv)
    mujoco.mju_sparse2dense(
        moment.reshape(1, -1), d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind
    )
    rig._apply_ligaments()
    k, q0 = np.array([0.12, 0.08]), np.array([-0.2, -0.1])
    for s_i, side in enumerate(SIDES):
        np.testing.assert_allclose(moment[rig._dadr[side][:, 0]], actuation.r, rtol=1e-12)
        np.testing.assert_allclose(
            d.qfrc_applied[rig._dadr[side][:, 0]], -k * (q[s_i] - q0), rtol=1e-12
        )


def test_free_closure_settles_on_the_springs_equilibrium(urdf_path, actuation):
    """Without gravity the free closure rests where ``r f = k (q - q0)``:
    ``q = q0 + r f / k`` (the closed form, not the library); with gravity the library's
    balance ``r f - E(q) - G(q)`` closes at rest."""
    f = 6.0
    settings = SimSettings(f_final=f, ramp_time=1.0, settle_time=0.5, gravity=(0.0, 0.0, 0.0))
    rec = GripperRig(None, settings, actuation, urdf_path=urdf_path).run()
    assert rec.at_rest and not rec.limit_active[-1]
    want = np.array([-0.2, -0.1]) + np.array([0.010, 0.008]) * f / np.array([0.12, 0.08])
    np.testing.assert_allclose(rec.q[-1], np.tile(want, (2, 1)), atol=1e-5)
    assert rec.f[-1] == pytest.approx(f, rel=1e-9)
    rec = GripperRig(
        None,
        SimSettings(f_final=f, ramp_time=1.0, settle_time=0.5),
        actuation,
        urdf_path=urdf_path,
    ).run()
    assert rec.at_rest and rec.is_balanced(tol=1e-4)
    assert np.all(np.abs(rec.q[-1] - want) > 1e-3)  # gravity moved it off the spring rest


def test_grasp_closes_the_balance_with_the_true_contact_forces(tmp_path, actuation):
    """A box held by both fingers (three phalanges touching): at rest
    ``r f - E(q) - G(q) = sum_j J_j^T F_j + J_w,j^T M_j`` with MuJoCo's forces."""
    import dataclasses

    o = GraspObject("box", None, (0.0, 0.0325), shape="box", size=(0.052, 0.039), angle=0.2)
    o = dataclasses.replace(o, spacing=2 * (o.extent((1, 0)) + 0.0005) + 0.015)
    path = tmp_path / "g.urdf"
    path.write_text(GRIPPERS["openhand"].urdf(o.spacing))
    settings = SimSettings(f_final=8.0, ramp_time=1.5, settle_time=0.5)
    rec = GripperRig(o, settings, actuation, urdf_path=path).run()
    assert rec.at_rest and not rec.limit_active[-1]
    assert (rec.force[-1] != 0).any(axis=-1).sum() >= 3
    rf = float(np.linalg.norm(np.asarray(actuation.r) * rec.f[-1]))
    for side in SIDES:
        assert np.linalg.norm(rec.balance(side)) < 1e-3 * rf, side
    assert np.all(
        np.abs(o.surface_distance(rec.point[-1][np.isfinite(rec.point[-1][..., 0])])) < 1e-5
    )


def test_rig_refuses_a_coupling_it_does_not_model(tmp_path):
    """A linkage finger (``<mimic>`` with multiplier 1.0585 and an offset) is neither a
    pin joint nor a rolling joint: refused, naming the joint."""
    text = gripper.two_finger_urdf(
        lambda side: linkage_finger_urdf(name=side), 0.06, thickness=0.014, width=0.018
    )
    path = tmp_path / "linkage.urdf"
    path.write_text(text)
    act = Actuation((0.01,), LinearSpring([0.1]))
    with pytest.raises(hm.ParameterError, match="left_distal_joint.*multiplier 1.0585"):
        GripperRig(None, SimSettings(), act, urdf_path=path)
