"""The MuJoCo grasp rig: the MJCF built from the gripper URDF agrees with the library's
model (kinematics, masses, tendon, gravity), its rolling-joint equalities hold, and the
simulated grasps close the generalised-force balance with their true contact forces."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest

import handmodel as hm
from handmodel.cli import main
from handmodel.designs import softhand

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo rig needs the [sim] extra")

from handmodel.paper.grasps import QUICK_SETTINGS, compare  # noqa: E402
from handmodel.sim.mujoco.objects import (  # noqa: E402
    CONTACT_THRESHOLD,
    GRIPPER_URDF,
    OBJECTS,
    SIDES,
    GraspObject,
    SimSettings,
    grasp_object,
)
from handmodel.sim.mujoco.record import (  # noqa: E402
    GraspRecord,
    generalized_balance,
    gripper_fingers,
)
from handmodel.sim.mujoco.rig import GripperRig, run_grasp  # noqa: E402

ROOT = GRIPPER_URDF.parents[1]

PARAMS = softhand.DEFAULTS
#: Balance tolerance, relative to |r f|. What remains at rest: the averaged half angles
#: differ from MuJoCo's two halves by the soft equality's violation (2e-4 rad), which
#: moves the Jacobians and gravity by about 4e-5 |r f|; the damping of the residual
#: speed (2e-3 rad/s) and the 1e-9 kg virtual links are below 1e-5 |r f|.
BALANCE_TOL = 1e-3


@pytest.fixture(scope="module")
def grasp() -> GraspRecord:
    """The 60 mm rigid cylinder grasp (proximal and distal contacts) with the default
    settings (3.5 s simulated)."""
    return run_grasp("rigid60")


@pytest.fixture(scope="module")
def free() -> GraspRecord:
    """The free closure (no object) at 5 N, held 1.5 s to settle."""
    return run_grasp(None, SimSettings(f_final=5.0, ramp_time=1.0, settle_time=1.5))


def _rf(record) -> float:
    return float(np.linalg.norm(np.asarray(PARAMS.r) * record.f[-1]))


# ---------------------------------------------------------------------- URDF
def test_bundled_gripper_urdf_is_the_generator_output():
    assert (ROOT / "urdf" / "softhand_gripper.urdf").read_text() == softhand.gripper_urdf()


def test_gripper_fingers_face_each_other():
    robot = hm.description.load(GRIPPER_URDF)
    s = softhand.GRIPPER_SPACING
    for side, sign in (("left", 1.0), ("right", -1.0)):
        chain = softhand.gripper_finger_chain(robot, side)
        fg = hm.Finger.from_description(robot, chain=chain, name=side)
        assert fg.n == 3 and fg.m == 3
        pts = fg.contact_points(np.zeros(3))
        dirs = fg.contact_directions(np.zeros(3))
        # extended: phalanx midpoints on the line x = -+s/2, palmar normals toward x = 0
        np.testing.assert_allclose(pts[:, 0], -sign * s / 2, atol=1e-12)
        np.testing.assert_allclose(dirs, np.tile([sign, 0, 0], (3, 1)), atol=1e-12)
        # the same kinematics as the bundled single finger, up to the mount
        single = softhand.finger()
        q = np.array([0.3, 0.5, 0.7])
        np.testing.assert_allclose(
            fg.reduced_jacobian(q), single.reduced_jacobian(q), rtol=1e-12, atol=1e-15
        )


def test_rig_fingers_are_the_hand_fingers_on_the_gripper_chains():
    """The rig takes its fingers from the description layer (Hand): the same chains as
    the gripper's own finger chains, the same kinematics as fingers built on them."""
    robot = hm.description.load(GRIPPER_URDF)
    hand = hm.Hand.from_description(robot)
    fingers = gripper_fingers(robot)
    assert tuple(fingers) == SIDES
    q = np.array([[0.3, 0.5, 0.7], [0.1, 0.2, 0.6]])
    for side in SIDES:
        chain = softhand.gripper_finger_chain(robot, side)
        assert list(hand.chains[side]) == chain
        own = hm.Finger.from_description(robot, chain=chain, name=side)
        fg = fingers[side]
        assert fg.phalanges == own.phalanges
        assert fg.coordinate_names == own.coordinate_names
        for a, b in zip(fg.kinematics(q), own.kinematics(q)):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(fg.gravity(q, (0, 0, -9.81)), own.gravity(q, (0, 0, -9.81)))
    assert {side: fg.phalanges for side, fg in GripperRig(None).fingers.items()} == {
        side: fg.phalanges for side, fg in fingers.items()
    }


def test_gripper_fingers_rejects_a_single_finger():
    with pytest.raises(hm.ParameterError, match="left, right"):
        gripper_fingers(hm.description.load(softhand.finger_urdf(), from_string=True))


def test_gripper_urdf_rejects_bad_geometry():
    with pytest.raises(hm.ParameterError, match="spacing"):
        softhand.gripper_urdf(spacing=0.01)
    with pytest.raises(hm.ParameterError, match="stagger"):
        softhand.gripper_urdf(stagger=-1.0)
    with pytest.raises(hm.ParameterError, match="rolling"):
        softhand.gripper_urdf(rolling=False)
    with pytest.raises(hm.ParameterError, match="side"):
        softhand.gripper_finger_chain(hm.description.load(GRIPPER_URDF), "middle")


# ---------------------------------------------------------------------- MJCF
def test_mjcf_kinematics_masses_and_tendon_match_the_library(rng):
    rig = GripperRig("rigid30")
    m, d = rig.model, rig.data
    assert m.neq == 6  # one equality per rolling joint, both fingers
    for side in SIDES:
        fg = rig.fingers[side]
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, lk) for lk in fg.phalanges]
        np.testing.assert_allclose(m.body_mass[ids], fg.masses, rtol=1e-12)
    for _ in range(3):
        q = rng.uniform(0.0, 0.7, size=(2, 3))
        for s_i, side in enumerate(SIDES):
            d.qpos[rig._qadr[side][:, 0]] = q[s_i]
            d.qpos[rig._qadr[side][:, 1]] = q[s_i]
        mujoco.mj_forward(m, d)
        for s_i, side in enumerate(SIDES):
            fg = rig.fingers[side]
            origins, rotations, _ = fg.kinematics(q[s_i])
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, lk) for lk in fg.phalanges]
            np.testing.assert_allclose(d.xpos[ids], origins[0], atol=1e-12)
            np.testing.assert_allclose(d.xmat[ids].reshape(-1, 3, 3), rotations[0], atol=1e-12)
            # tendon: generalised force per newton, summed over the two halves, is r
            moment = np.zeros(m.nv)
            mujoco.mju_sparse2dense(
                moment.reshape(1, -1),
                d.actuator_moment,
                d.moment_rownnz,
                d.moment_rowadr,
                d.moment_colind,
            )
            arms = moment[rig._dadr[side]].sum(axis=1)
            np.testing.assert_allclose(arms, PARAMS.r, rtol=1e-12)
            # gravity: MuJoCo's bias force at rest, summed over halves, is the library's G
            bias = d.qfrc_bias[rig._dadr[side]].sum(axis=1)
            np.testing.assert_allclose(
                bias, fg.gravity(q[s_i], SimSettings().gravity), rtol=1e-6, atol=1e-9
            )


def test_mjcf_rejects_mesh_collisions(tmp_path):
    text = softhand.finger_urdf().replace(
        '<collision><origin xyz="0.0045 0 0" rpy="0 0 0"/><geometry><box size="0.022 0.016 '
        '0.014"/></geometry></collision>',
        '<collision><geometry><mesh filename="phalanx.stl"/></geometry></collision>',
        1,
    )
    from handmodel.sim.mujoco import mjcf as _mjcf

    robot = hm.description.load(text, from_string=True)
    with pytest.raises(hm.URDFError, match="primitive"):
        _mjcf.body_tree(robot)


# ---------------------------------------------------------------------- free closure
def test_free_closure_matches_the_model_balance(free):
    assert np.all(free.contacts[-1] == 0)
    assert not free.limit_active[-1]
    assert free.speed[-1] < 1e-3
    assert free.equality_error[-1] < 1e-3  # the two halves of each rolling joint agree
    fingers = free.fingers()
    for s_i, side in enumerate(SIDES):
        q = free.q[-1, s_i]
        assert np.all(q > 0.1)  # it did close
        residual = (
            np.asarray(PARAMS.r) * free.f[-1]
            - PARAMS.ligament().torque(q)
            - fingers[side].gravity(q, free.settings.gravity)
        )
        assert np.linalg.norm(residual) < 1e-4 * _rf(free)
    np.testing.assert_allclose(free.f[-1], 5.0, rtol=1e-12)
    # the self-check is not vacuous: the record of a 5 N closure does not balance 6 N
    shifted = dataclasses.replace(free, f=free.f * 1.2)
    assert free.is_balanced(1e-4) and not shifted.is_balanced(1e-2)


def test_free_closure_gives_no_estimated_force(free):
    cmp = compare(free)
    assert np.all(cmp.estimated[-1] < 1e-3)


# ---------------------------------------------------------------------- grasp
def test_grasp_balance_closes_with_true_contact_forces(grasp):
    """r f - E(q) - G(q) - sum_j J_j(q)^T F_j = 0 at the settled end, with J_j from
    Finger.point_jacobian at MuJoCo's contact points and F_j its contact forces."""
    assert not grasp.limit_active[-1]
    assert grasp.speed[-1] < 0.02
    fingers = grasp.fingers()
    for s_i, side in enumerate(SIDES):
        fg = fingers[side]
        q, f = grasp.q[-1, s_i], grasp.f[-1]
        touched = np.flatnonzero(np.linalg.norm(grasp.force[-1, s_i], axis=-1) > 0.1)
        assert len(touched) >= 2  # a real grasp: several phalanges carry load
        tau = np.asarray(PARAMS.r) * f - PARAMS.ligament().torque(q)
        tau = tau - fg.gravity(q, grasp.settings.gravity)
        origins, rotations, jac = fg.kinematics(q)
        explained = np.zeros(3)
        for j in range(fg.m):
            F = grasp.force[-1, s_i, j]
            if not np.any(F):
                continue
            p_local = rotations[0, j].T @ (grasp.point[-1, s_i, j] - origins[0, j])
            _, J = fg.point_jacobian(q, j, p_local)
            explained += J[0].T @ F + jac[0, j, 3:].T @ grasp.moment[-1, s_i, j]
        assert np.linalg.norm(tau - explained) < BALANCE_TOL * _rf(grasp)
        # the contact forces are what makes it balance: without them it is far off
        assert np.linalg.norm(tau) > 100 * BALANCE_TOL * _rf(grasp)
        # the module's own balance agrees
        np.testing.assert_allclose(grasp.balance(side), tau - explained, atol=1e-12)
    assert grasp.is_balanced(BALANCE_TOL)


def test_grasp_equalities_hold_and_forces_push_on_the_object(grasp):
    assert grasp.equality_error[-1] < 1e-3
    cmp = compare(grasp)
    # at rest the loaded faces push on the object along their palmar normals (during
    # the closure a knuckle corner may graze it sideways)
    assert cmp.true_normal[-1].min() > -1e-6
    assert cmp.true_normal[-1].max() > 0.5
    # a rigid object barely penetrates
    assert grasp.penetration.max() < 1e-4
    # tendon force: the commanded ramp, read back from MuJoCo
    np.testing.assert_allclose(grasp.f, grasp.settings.tendon_force(grasp.time), atol=1e-9)


def test_comparison_is_the_estimator_on_the_recorded_posture(grasp):
    cmp = compare(grasp)
    fg = grasp.fingers()["left"]
    est = hm.ContactEstimator(fg, PARAMS.ligament(), PARAMS.r).estimate(
        grasp.q[:, 0], grasp.f, grasp.settings.gravity
    )
    np.testing.assert_allclose(cmp.estimated[:, 0], est.forces, atol=1e-12)
    normals = fg.contact_directions(grasp.q[:, 0])
    np.testing.assert_allclose(
        cmp.true_normal[:, 0], np.einsum("tkc,tkc->tk", grasp.force[:, 0], normals), atol=1e-12
    )
    true_c, est_c = cmp.in_contact()
    np.testing.assert_array_equal(true_c, cmp.true_normal[-1] > CONTACT_THRESHOLD)
    np.testing.assert_array_equal(est_c, cmp.estimated[-1] > CONTACT_THRESHOLD)
    e = cmp.estimated[-1] - cmp.true_normal[-1]
    np.testing.assert_allclose(
        cmp.relative_error()[0], np.linalg.norm(e[0]) / np.linalg.norm(cmp.true_normal[-1, 0])
    )
    summary = cmp.summary()
    json.dumps(summary)  # JSON-ready
    assert summary["fingers"]["left"]["balance_residual_relative"] < BALANCE_TOL


def test_estimate_is_exact_where_the_hypotheses_hold():
    """Frictionless face contacts push along the phalanx normals (H2*); given the true
    contact points instead of the midpoints (H1*), the estimator recovers MuJoCo's forces
    to the balance tolerance. At the midpoints it does not: the error is H1*'s."""
    # a 30 mm cylinder between close fingers (45 mm apart), touched by the proximal and
    # distal faces: without friction the experiments' objects slip out to the fingertips
    obj = dataclasses.replace(
        OBJECTS["rigid30"], center=(0.0, 0.0175), spacing=0.045, friction=0.0
    )
    rec = run_grasp(obj)
    cmp = compare(rec)
    fg = rec.fingers()["left"]
    q = rec.q[-1, 0]
    assert np.abs(cmp.true_tangential[-1, 0]).max() < 1e-6  # frictionless indeed
    origins, rotations, _ = fg.kinematics(q)
    contacts = {}
    for j, ph in enumerate(fg.phalanx_info):
        p = rec.point[-1, 0, j]
        if not np.any(np.isnan(p)):
            contacts[ph.link] = (rotations[0, j].T @ (p - origins[0, j]), ph.normal)
    assert len(contacts) >= 2
    robot = hm.description.load(rec.urdf, from_string=True)
    located = hm.Finger.from_description(robot, contacts, chain=list(fg.joints), name="left")
    est = hm.ContactEstimator(located, PARAMS.ligament(), PARAMS.r).estimate(
        q, rec.f[-1], rec.settings.gravity
    )
    true = cmp.true_normal[-1, 0]
    scale = np.linalg.norm(true)
    assert np.linalg.norm(est.forces - true) < 1e-3 * scale
    # the midpoint estimate of the same state is far off: H1* alone costs > 10 %
    assert np.linalg.norm(cmp.estimated[-1, 0] - true) > 0.1 * scale


# ---------------------------------------------------------------------- outputs, errors
def test_reproduce_grasps_command_writes_figures_and_json(tmp_path, capsys):
    out = tmp_path / "grasps"
    assert main(["reproduce", "grasps", "--out", str(out), "--quick", "--no-progress"]) == 0
    for name in ("grasps_forces.png", "grasps_postures.png", "grasps.json"):
        assert (out / name).stat().st_size > 0
    data = json.loads((out / "grasps.json").read_text())
    assert [o["object"]["name"] for o in data["objects"]] == list(OBJECTS)
    printed = capsys.readouterr().out
    assert "rel. err" in printed and "soft60" in printed


def test_offscreen_image_of_the_settled_grasp():
    rig = GripperRig("rigid60", QUICK_SETTINGS)
    rig.run()
    try:
        img = rig.render(160, 120)
    except hm.ViewerError as e:  # no EGL/OSMesa on this machine: matplotlib drawing only
        pytest.skip(f"no offscreen OpenGL: {e}")
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 5  # not a blank frame


def test_bad_inputs_name_the_culprit():
    with pytest.raises(hm.ParameterError, match="rigid30"):
        grasp_object("sphere")
    with pytest.raises(hm.ParameterError, match="timestep"):
        SimSettings(timestep=0.0)
    with pytest.raises(hm.ParameterError, match="record_every"):
        SimSettings(record_every=1e-5)
    with pytest.raises(hm.ParameterError, match="rest_speed"):
        SimSettings(rest_speed=0.0)
    with pytest.raises(hm.ParameterError, match="rest_timeout"):
        SimSettings(rest_timeout=-1.0)
    with pytest.raises(hm.ParameterError, match="noslip_iterations"):
        SimSettings(noslip_iterations=2.5)
    with pytest.raises(hm.ParameterError, match="radius"):
        GraspObject("bad", -0.01, (0.0, 0.02))
    with pytest.raises(hm.ParameterError, match="solimp"):
        GraspObject("bad", 0.01, (0.0, 0.02), solimp=(0.9, 1.2, 0.001))
    with pytest.raises(hm.InputError, match="side"):
        generalized_balance(None, "middle")


def test_missing_mujoco_raises_optional_dependency_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(hm.OptionalDependencyError, match=r"handmodel\[sim\]"):
        GripperRig()
