"""Constraint projection: reduced quantities against Pinocchio's full model and its own
mimic model, and against independent derivations (finite differences, energy)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import handmodel as hm
from handmodel.designs import softhand


def _add_contact_frames(model, finger: hm.Finger) -> list[int]:
    """Add an operational frame at every contact point; return their ids."""
    fids = []
    for c in finger.contacts:
        body = model.frames[model.getFrameId(c.link, pin.BODY)]
        placement = body.placement * pin.SE3(np.eye(3), c.point)
        frame = pin.Frame(f"{c.link}_probe", body.parentJoint, placement, pin.FrameType.OP_FRAME)
        fids.append(model.addFrame(frame))
    return fids


def _full_jacobians(finger: hm.Finger, q_full: np.ndarray):
    """Translational Jacobians (3, n_full) and placements of the contact points, straight
    from Pinocchio's full model."""
    model = finger.model.copy()
    fids = _add_contact_frames(model, finger)
    data = model.createData()
    pin.computeJointJacobians(model, data, q_full)
    pin.updateFramePlacements(model, data)
    jacs = [pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f in fids]
    return jacs, [data.oMf[f] for f in fids]


def test_reduced_jacobian_is_full_jacobian_times_S(softhand_finger, rng):
    finger = softhand_finger
    for _ in range(5):
        q = rng.uniform(finger.lower, finger.upper)
        q_full = finger.full_configuration(q)
        jacs, placements = _full_jacobians(finger, q_full)
        A = finger.reduced_jacobian(q)
        for j, (J_full, M) in enumerate(zip(jacs, placements)):
            n_world = M.rotation @ finger.contacts[j].direction
            np.testing.assert_allclose(A[:, j], finger.S.T @ J_full.T @ n_world, atol=1e-14)


def test_reduced_gravity_is_S_transpose_full_gravity(softhand_finger, rng):
    finger = softhand_finger
    model = finger.model.copy()
    data = model.createData()
    g = np.array([0.3, -2.0, -9.5])
    model.gravity.linear = g
    for _ in range(5):
        q = rng.uniform(finger.lower, finger.upper)
        g_full = pin.computeGeneralizedGravity(model, data, finger.full_configuration(q))
        np.testing.assert_allclose(finger.gravity(q, g), finger.S.T @ g_full, atol=1e-15)


def test_gravity_is_gradient_of_potential_energy(softhand_finger, rng):
    """G(q) = dV/dq with V = -sum_i m_i g . c_i(q): an independent derivation."""
    finger = softhand_finger
    model, data = finger.model, finger.model.createData()
    g = np.array([0.0, 0.0, -9.81])

    def potential(q):
        pin.forwardKinematics(model, data, finger.full_configuration(q))
        total = 0.0
        for i in range(1, model.njoints):
            com = data.oMi[i].act(model.inertias[i].lever)
            total -= model.inertias[i].mass * g @ com
        return total

    h = 1e-6
    for _ in range(3):
        q = rng.uniform(finger.lower + 0.01, finger.upper - 0.01)
        fd = np.array(
            [(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(finger.n)]
        )
        np.testing.assert_allclose(finger.gravity(q, g), fd, rtol=1e-7, atol=1e-11)


def test_contact_point_jacobian_matches_central_differences(softhand_finger, rng):
    finger = softhand_finger
    h = 1e-6
    for _ in range(3):
        q = rng.uniform(finger.lower, finger.upper)
        _, _, J = finger.contact_frames(q)
        fd = np.stack(
            [
                (finger.contact_points(q + h * e) - finger.contact_points(q - h * e)) / (2 * h)
                for e in np.eye(finger.n)
            ],
            axis=-1,
        )
        np.testing.assert_allclose(J[0], fd, atol=1e-9)


def test_generic_path_agrees_with_pinocchio_mimic_model(softhand_finger, rng):
    """Where Pinocchio's own mimic parser loads the file, both reductions agree."""
    finger = softhand_finger
    mimic = pin.buildModelFromXML(finger.robot.xml, True)
    if mimic.nq != finger.n:
        pytest.skip("this Pinocchio build does not reduce mimic joints")
    fids = _add_contact_frames(mimic, finger)
    data = mimic.createData()
    mimic.gravity.linear = np.array([0.0, 0.0, -9.81])
    for _ in range(5):
        q = rng.uniform(finger.lower, finger.upper)
        pin.computeJointJacobians(mimic, data, q)
        pin.updateFramePlacements(mimic, data)
        A = finger.reduced_jacobian(q)
        for j, fid in enumerate(fids):
            J = pin.getFrameJacobian(mimic, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            n_world = data.oMf[fid].rotation @ finger.contacts[j].direction
            np.testing.assert_allclose(A[:, j], J.T @ n_world, atol=1e-14)
        np.testing.assert_allclose(
            finger.gravity(q), pin.computeGeneralizedGravity(mimic, data, q), atol=1e-14
        )


def test_closed_form_equals_generic_path(softhand_finger, rng):
    """Paper eq. (22)-(23), corrected a23, against the URDF path, over random postures."""
    finger = softhand_finger
    p = softhand.DEFAULTS
    h = rng.uniform(-0.2, np.pi / 2, size=(200, 3))  # inside and outside the joint limits
    A = finger.reduced_jacobian(h)
    C = softhand.closed_form_jacobian(2 * h, p.L, p.D)
    np.testing.assert_allclose(A, C, rtol=0, atol=1e-9 * p.L)
    assert np.max(np.abs(A - C)) < 1e-15


def test_closed_form_for_other_dimensions(rng):
    L, D = 0.021, 0.007
    finger = softhand.finger(L=L, D=D)
    h = rng.uniform(0, np.pi / 4, size=(50, 3))
    np.testing.assert_allclose(
        finger.reduced_jacobian(h), softhand.closed_form_jacobian(2 * h, L, D), atol=1e-15
    )


def test_printed_a23_differs_from_the_generic_path(softhand_finger):
    """The bracket typo of eq. (23) as printed: D[cos(q3 + q2/2)] + 2cos(q3/2) + L[...]."""
    p = softhand.DEFAULTS
    q = np.array([0.4, 0.8, 0.6])  # relative angles
    a23_printed = (
        p.D * np.cos(q[2] + q[1] / 2) + 2 * np.cos(q[2] / 2) + p.L * (2 * np.cos(q[2]) + 1)
    )
    a23 = softhand_finger.reduced_jacobian(q / 2)[1, 2]
    assert abs(a23_printed - a23) > 1.0  # off by 2 cos(q3/2) (1 - D) in metres: not a length


def test_jacobian_is_upper_triangular(softhand_finger, rng):
    A = softhand_finger.reduced_jacobian(rng.uniform(0, 0.7, size=(20, 3)))
    assert np.all(A[:, np.tril_indices(3, -1)[0], np.tril_indices(3, -1)[1]] == 0)
    assert np.all(np.diagonal(A, axis1=1, axis2=2) > 0)
