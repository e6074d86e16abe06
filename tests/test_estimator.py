"""The estimators of eq. (6) and (17)-(19): exact recovery, the naive failure, flags."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand

P = softhand.DEFAULTS


def _problem_with_tau(est: hm.ContactEstimator, q, tau) -> hm.EstimationProblem:
    """A built problem whose right-hand side is replaced by a known ``tau``."""
    prob = est.build(q, 0.0)
    return dataclasses.replace(prob, tau=np.atleast_2d(tau))


def _equilibrium_f_and_truth(finger, rng, count):
    """Random postures and true forces; the tendon force that balances them exactly is
    found by giving each sample its own moment arms: r_s f = J_r^T lambda + E + G."""
    q = rng.uniform(finger.lower + 0.02, finger.upper, size=(count, finger.n))
    lam = rng.uniform(0.05, 1.0, size=(count, finger.m))
    A = finger.reduced_jacobian(q)
    rhs = np.einsum("nij,nj->ni", A, lam) + P.ligament().torque(q) + finger.gravity(q)
    return q, lam, rhs


@pytest.mark.parametrize("method", ["paper", "nnls"])
def test_exact_recovery_of_midpoint_normal_forces(softhand_finger, rng, method):
    finger = softhand_finger
    q, lam, rhs = _equilibrium_f_and_truth(finger, rng, 50)
    f = 10.0
    for s in range(len(q)):  # each sample: the transmission that makes f balance it
        est = hm.ContactEstimator(
            finger, elastic=P.ligament(), transmission=rhs[s] / f, method=method
        )
        res = est.estimate(q[s], f, g=(0.0, 0.0, -9.81))
        np.testing.assert_allclose(res.forces, lam[s], rtol=0, atol=1e-9)
        assert res.valid and not res.clipped.any()
        assert res.residual_norm < 1e-12


def test_batched_equals_per_sample(softhand_finger, rng):
    finger = softhand_finger
    est = hm.ContactEstimator(finger, elastic=P.ligament(), transmission=P.r)
    q = rng.uniform(finger.lower, finger.upper, size=(20, 3))
    f = rng.uniform(2.0, 9.0, size=20)
    g = rng.normal(size=(20, 3))
    batch = est.estimate(q, f, g=g)
    assert batch.forces.shape == (20, 3) and batch.valid.shape == (20,)
    for s in range(20):
        one = est.estimate(q[s], f[s], g=g[s])
        np.testing.assert_allclose(one.forces, batch.forces[s], atol=1e-15)
        np.testing.assert_allclose(one.residual, batch.residual[s], atol=1e-15)


def test_tau_is_tendon_minus_springs_minus_gravity(softhand_finger, rng):
    finger = softhand_finger
    est = hm.ContactEstimator(finger, elastic=P.ligament(), transmission=P.r)
    q = rng.uniform(finger.lower, finger.upper, size=(4, 3))
    g = np.array([0.0, -9.81, 0.0])
    prob = est.build(q, 7.0, g=g)
    expected = 7.0 * np.asarray(P.r) - P.ligament().torque(q) - finger.gravity(q, g)
    np.testing.assert_allclose(prob.tau, expected, atol=1e-15)
    no_g = est.build(q, 7.0)
    np.testing.assert_allclose(no_g.gravity, 0.0)


def test_negative_components_are_clipped_and_flagged(softhand_finger):
    finger = softhand_finger
    est = hm.ContactEstimator(finger, transmission=P.r)
    q = np.array([0.3, 0.3, 0.3])
    A = finger.reduced_jacobian(q)
    lam = np.array([0.4, -0.2, 0.5])  # an adhesive force the model cannot have
    res = est.solve(_problem_with_tau(est, q, A @ lam))
    np.testing.assert_allclose(res.raw, lam, atol=1e-12)
    np.testing.assert_array_equal(res.clipped, [False, True, False])
    np.testing.assert_allclose(res.forces, [0.4, 0.0, 0.5], atol=1e-12)
    assert res.residual_norm > 1e-3  # what clipping leaves unexplained is reported
    nnls = hm.ContactEstimator(finger, transmission=P.r, method="nnls")
    res2 = nnls.solve(_problem_with_tau(nnls, q, A @ lam))
    assert np.all(res2.forces >= 0)
    assert res2.residual_norm <= res.residual_norm + 1e-15  # NNLS is optimal among lambda >= 0


def test_fig3_naive_pseudo_inverse_fails(rng):
    """Paper Fig. 3: a 3-DoF finger of equal phalanges grasps a sphere; equal forces F at
    the middle of the medial and distal phalanges. The paper's estimator recovers both;
    the naive minimum-norm wrench puts its largest force on the distal phalanx along a
    line of action that misses the finger, and loads the proximal phalanx, which carries
    nothing."""
    finger = softhand.finger(rolling=False, L=0.03)
    q = np.radians([20.0, 45.0, 45.0])
    F = 1.0
    A = finger.reduced_jacobian(q)
    tau = A @ np.array([0.0, F, F])
    paper = hm.ContactEstimator(finger, transmission=np.ones(3))
    np.testing.assert_allclose(
        paper.solve(_problem_with_tau(paper, q, tau)).forces, [0, F, F], atol=1e-12
    )

    naive = hm.ContactEstimator(finger, transmission=np.ones(3), method="pinv")
    res = naive.solve(_problem_with_tau(naive, q, tau))
    force = np.hypot(res.details.wrenches[:, 0], res.details.wrenches[:, 1])
    # the wrenches do explain the torques (minimum norm is a solution) ...
    W_tau = np.zeros(3)
    _, rot, jac = finger.kinematics(q)
    _, dirs, Jp = finger.contact_frames(q)
    u = np.einsum("kij,kj->ki", rot[0], [p.direction for p in finger.phalanx_info])
    for j in range(3):
        Fvec = res.details.wrenches[j, 0] * u[j] + res.details.wrenches[j, 1] * dirs[0, j]
        W_tau += Jp[0, j].T @ Fvec + jac[0, j, 3:].T @ (
            res.details.wrenches[j, 2] * finger.flexion_axis
        )
    np.testing.assert_allclose(W_tau, tau, atol=1e-12)
    # ... but not as the two normal forces that produced them
    assert np.argmax(force) == 2
    assert res.details.off_phalanx[2]
    assert abs(res.details.line_offset[2]) > finger.phalanx_info[2].length / 2
    assert force[0] > 0.01 * F
    assert np.linalg.norm(res.forces - [0, F, F]) > 0.3 * F


def test_ill_conditioned_posture_is_flagged():
    """Contacts pushing along the phalanx axis produce no torque on their own joint: the
    contact map is singular and the sample must be flagged, not returned as valid."""
    base = softhand.finger(rolling=False)
    contacts = {p.link: (p.midpoint, p.direction) for p in base.phalanx_info}
    finger = hm.Finger.from_description(base.robot, contacts)
    est = hm.ContactEstimator(finger, transmission=[0.01, 0.01, 0.01])
    res = est.estimate([0.0, 0.0, 0.0], 1.0)
    assert res.ill_conditioned and not res.valid
    assert np.all(np.isfinite(res.forces))


def test_out_of_limits_postures_are_flagged(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, elastic=P.ligament(), transmission=P.r)
    res = est.estimate([[0.2, 0.2, 0.2], [0.2, 1.2, 0.2], [-0.1, 0.2, 0.2]], 5.0)
    np.testing.assert_array_equal(res.out_of_limits, [False, True, True])
    np.testing.assert_array_equal(res.valid, [True, False, False])


def test_estimate_vectors_are_forces_along_directions(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, elastic=P.ligament(), transmission=P.r)
    res = est.estimate([0.3, 0.4, 0.5], 8.0)
    np.testing.assert_allclose(res.vectors, res.forces[:, None] * res.directions)
    np.testing.assert_allclose(np.linalg.norm(res.directions, axis=-1), 1.0)
    np.testing.assert_allclose(res.points, softhand_finger.contact_points([0.3, 0.4, 0.5]))


@pytest.mark.parametrize(
    ("q", "f", "g", "argument"),
    [
        ([0.1, 0.2], 1.0, None, "q"),
        ([[0.1, 0.2, 0.3, 0.4]], 1.0, None, "q"),
        ([0.1, np.nan, 0.3], 1.0, None, "q"),
        ([0.1, 0.2, 0.3], np.inf, None, "f"),
        ([[0.1, 0.2, 0.3]] * 2, [1.0, 2.0, 3.0], None, "f"),
        ([0.1, 0.2, 0.3], 1.0, [0.0, 9.81], "g"),
        ([0.1, 0.2, 0.3], 1.0, [0.0, np.nan, 9.81], "g"),
    ],
)
def test_bad_inputs_raise_input_error(softhand_finger, q, f, g, argument):
    est = hm.ContactEstimator(softhand_finger, elastic=P.ligament(), transmission=P.r)
    with pytest.raises(hm.InputError) as info:
        est.estimate(q, f, g=g)
    assert info.value.argument == argument
    assert argument in str(info.value)


def test_bad_estimator_parameters(softhand_finger):
    with pytest.raises(hm.ParameterError, match="choose one of"):
        hm.ContactEstimator(softhand_finger, transmission=P.r, method="magic")
    with pytest.raises(hm.ParameterError, match="3 coordinates"):
        hm.ContactEstimator(softhand_finger, transmission=[0.01, 0.01])
    with pytest.raises(hm.ParameterError, match="transmission"):
        hm.ContactEstimator(softhand_finger)
    with pytest.raises(hm.ParameterError, match="elastic field"):
        hm.ContactEstimator(softhand_finger, elastic=hm.LinearSpring([1.0, 1.0]), transmission=P.r)
    with pytest.raises(hm.ParameterError, match="finite"):
        hm.ContactEstimator(softhand_finger, transmission=[0.01, np.nan, 0.01])


def test_errors_share_the_root_type(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, transmission=P.r)
    with pytest.raises(hm.HandModelError):
        est.estimate([np.nan, 0, 0], 1.0)
