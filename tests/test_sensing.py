"""IMU filters, joint angles from IMUs, synthetic sensors."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs.softhand import DEFAULTS
from handmodel.sensing import filters, imu, mahony, quaternion, synthetic

G = (0.0, 0.0, -9.81)
RATE = 200.0  # [Hz]


def _random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return quaternion.quat_to_matrix(q), q


@pytest.fixture(scope="module")
def closure(softhand_finger):
    """A 4 s free closure of the bundled finger at 200 Hz: time, q, f."""
    t = np.arange(0.0, 4.0, 1 / RATE)
    f = 1.2 + 6.8 * np.sin(np.pi * t / 4.0) ** 2
    q = synthetic.free_closure(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    return t, q, f


def _angle_error_deg(finger, quats, q, **kw):
    post = imu.joint_angles(finger, quats, **kw)
    return np.degrees(np.abs(post.theta - finger.relative_angles(q))), post


# ---------------------------------------------------------------------- quaternions
def test_quaternion_matrix_round_trip(rng):
    R, q = _random_rotations(rng, 200)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    q2 = quaternion.matrix_to_quat(R)
    # same rotation up to the sign of the quaternion
    assert np.allclose(np.abs(np.sum(q * q2, axis=1)), 1.0, atol=1e-12)
    assert np.allclose(quaternion.quat_to_matrix(q2), R, atol=1e-12)


def test_quaternion_product_composes_rotations(rng):
    Ra, qa = _random_rotations(rng, 50)
    Rb, qb = _random_rotations(rng, 50)
    assert np.allclose(
        quaternion.quat_to_matrix(quaternion.quat_multiply(qa, qb)), Ra @ Rb, atol=1e-12
    )


def test_exp_log_inverse(rng):
    v = rng.normal(size=(100, 3))
    v *= (rng.uniform(0, np.pi - 1e-3, 100) / np.linalg.norm(v, axis=1))[:, None]
    assert np.allclose(quaternion.quat_log(quaternion.quat_exp(v)), v, atol=1e-12)
    # Rodrigues' formula, independently
    k = v[0] / np.linalg.norm(v[0])
    a = np.linalg.norm(v[0])
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    assert np.allclose(quaternion.quat_to_matrix(quaternion.quat_exp(v[0])), R, atol=1e-12)


def test_twist_angle_ignores_swing():
    axis = np.array([0.0, 1.0, 0.0])
    twist = quaternion.quat_exp(np.array([0.0, 0.7, 0.0]))
    swing = quaternion.quat_exp(np.array([0.0, 0.0, 1e-3]))
    assert imu.twist_angle(twist, axis) == pytest.approx(0.7, abs=1e-14)
    # a small swing about a perpendicular axis changes the twist only to second order
    assert imu.twist_angle(quaternion.quat_multiply(swing, twist), axis) == pytest.approx(
        0.7, abs=1e-6
    )


# ---------------------------------------------------------------------- synthetic readings
def test_static_imus_read_gravity(softhand_finger):
    """At rest, each accelerometer reads +|g| along the inertial vertical, gyros zero."""
    t = np.arange(5) / RATE
    q = np.tile([0.2, 0.4, 0.6], (5, 1))
    s = synthetic.imu_readings(softhand_finger, t, q, G)
    assert np.allclose(s.gyr, 0.0, atol=1e-12)
    Rw = quaternion.quat_to_matrix(s.orientations)  # IMU -> inertial
    up = np.einsum("nkji,j->nki", Rw, [0.0, 0.0, 9.81])
    assert np.allclose(s.acc, up, atol=1e-10)


def test_integrating_synthetic_gyro_reproduces_orientation(softhand_finger, closure):
    """k_P = k_I = 0: the filter is pure integration, which inverts the generator."""
    t, q, _ = closure
    s = synthetic.imu_readings(softhand_finger, t, q, G)
    Q, _ = mahony.MahonyFilter(k_P=0.0, k_I=0.0).run(
        s.gyr, s.acc, np.gradient(t), q0=s.orientations[0]
    )
    d = quaternion.quat_multiply(quaternion.quat_conjugate(s.orientations), Q)
    assert np.max(np.linalg.norm(quaternion.quat_log(d), axis=-1)) < 1e-10


def test_free_closure_balances(softhand_finger, closure):
    _, q, f = closure
    el = DEFAULTS.ligament()
    res = np.asarray(DEFAULTS.r) * f[:, None] - el.torque(q) - softhand_finger.gravity(q, G)
    assert np.max(np.abs(res)) < 1e-12
    assert np.all(softhand_finger.within_limits(q))


def test_free_closure_rejects_unreachable_force(softhand_finger):
    with pytest.raises(hm.SolverError, match=r"f\[1\].*proximal"):
        synthetic.free_closure(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, [2.0, 50.0])


def test_motor_current_inverts_motor():
    motor = hm.Motor(20.0, offset=0.1)
    f = np.linspace(0, 8, 9)
    assert np.allclose(motor.force(synthetic.motor_current(f, motor)), f, atol=1e-14)


# ---------------------------------------------------------------------- joint angles
def test_true_orientations_give_exact_angles(softhand_finger, closure):
    t, q, _ = closure
    s = synthetic.imu_readings(softhand_finger, t, q, G)
    err, post = _angle_error_deg(softhand_finger, s.orientations, q)
    assert err.max() < 1e-10
    assert np.allclose(post.q, q, atol=1e-12)
    assert np.allclose(post.gravity, G, atol=1e-12)


def test_joint_angles_tilted_base_mounting_and_headings(softhand_finger, closure, rng):
    """Tilted base, rotated IMU mountings and an arbitrary heading per IMU (what a
    6-axis filter produces): the angles and gravity are still exact."""
    t, q, _ = closure
    m = softhand_finger.m
    g = np.array([2.0, 1.0, -9.5])
    M, _ = _random_rotations(rng, m + 1)
    s = synthetic.imu_readings(softhand_finger, t, q, g, mounting=M)
    psi = rng.uniform(-np.pi, np.pi, m + 1)
    half = psi / 2
    heading = np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=-1)
    Q = quaternion.quat_multiply(heading[None], s.orientations)
    err, post = _angle_error_deg(softhand_finger, Q, q, mounting=M, initial_posture=q[0], g_base=g)
    assert err.max() < 1e-9
    assert np.allclose(post.gravity, np.linalg.norm(g) * g / np.linalg.norm(g), atol=1e-9)
    # without the heading alignment the angles are wrong: the alignment is doing work
    bad, _ = _angle_error_deg(softhand_finger, Q, q, mounting=M, g_base=g, align_heading=False)
    assert bad.max() > 1.0


def test_joint_angles_without_base_imu(softhand_finger, closure):
    t, q, _ = closure
    s = synthetic.imu_readings(softhand_finger, t, q, G)
    err, post = _angle_error_deg(softhand_finger, s.orientations[:, 1:], q, base=False, g_base=G)
    assert err.max() < 1e-9
    assert np.allclose(post.gravity, G)


def test_joint_angles_shape_error(softhand_finger):
    with pytest.raises(hm.InputError, match=r"\(N, 4, 4\)"):
        imu.joint_angles(softhand_finger, np.zeros((3, 2, 4)))


# ---------------------------------------------------------------------- the filters
# Stated errors on the 4 s closure at 200 Hz [deg], max over samples and joints.
NOISE_FREE_LIMIT = {"vqf": 0.15, "mahony": 0.5}
NOISY_LIMIT = {"vqf": 0.2, "mahony": 0.8}
NOISE = {"acc_noise": 0.02, "gyr_noise": 0.002, "gyr_bias": 0.002}


@pytest.mark.parametrize("method", ["vqf", "mahony"])
def test_filter_recovers_joint_angles_noise_free(softhand_finger, closure, method):
    t, q, _ = closure
    s = synthetic.imu_readings(softhand_finger, t, q, G)
    Q = filters.orientations(t, s.gyr, s.acc, method)
    err, post = _angle_error_deg(softhand_finger, Q, q)
    assert err.max() < NOISE_FREE_LIMIT[method]
    assert np.max(np.abs(post.gravity - G)) < 0.05


@pytest.mark.parametrize("method", ["vqf", "mahony"])
def test_filter_recovers_joint_angles_noisy(softhand_finger, closure, method):
    t, q, _ = closure
    s = synthetic.imu_readings(softhand_finger, t, q, G, rng=7, **NOISE)
    Q = filters.orientations(t, s.gyr, s.acc, method)
    err, _ = _angle_error_deg(softhand_finger, Q, q)
    assert err.max() < NOISY_LIMIT[method]


def test_mahony_matches_ahrs(softhand_finger, closure):
    """Same algorithm, same data: the first-order step agrees with ahrs' Mahony to
    round-off; the exponential-map step differs only at second order in dt."""
    pytest.importorskip("ahrs")
    t, q, _ = closure
    t, q = t[:300], q[:300]
    s = synthetic.imu_readings(softhand_finger, t, q, G, rng=3, **NOISE)
    ref = filters.orientations(t, s.gyr, s.acc, "ahrs", k_I=0.3)  # ahrs' own default gains
    dt = np.concatenate([[t[1] - t[0]], np.diff(t)])
    euler, _ = mahony.MahonyFilter(integration="euler").run(s.gyr, s.acc, dt)
    exp, _ = mahony.MahonyFilter().run(s.gyr, s.acc, dt)

    def angle(a, b):
        return np.max(
            np.linalg.norm(
                quaternion.quat_log(quaternion.quat_multiply(quaternion.quat_conjugate(a), b)),
                axis=-1,
            )
        )

    assert angle(euler, ref) < 1e-10
    assert 0 < angle(exp, ref) < 1e-4


def test_vqf_rejects_uneven_sampling(softhand_finger, closure):
    t, q, _ = closure
    t2 = t.copy()
    t2[100:] += 0.003
    s = synthetic.imu_readings(softhand_finger, t2, q, G)
    with pytest.raises(hm.InputError, match="constant sample rate.*sample 100"):
        filters.orientations(t2, s.gyr, s.acc, "vqf")
    # Mahony takes any sample times
    Q = filters.orientations(t2, s.gyr, s.acc, "mahony")
    err, _ = _angle_error_deg(softhand_finger, Q, q)
    assert err.max() < NOISE_FREE_LIMIT["mahony"]


def test_filter_argument_errors():
    with pytest.raises(hm.ParameterError, match="vqf, mahony, ahrs"):
        filters.orientations(np.arange(3.0), np.zeros((3, 3)), np.ones((3, 3)), "kalman")
    with pytest.raises(hm.InputError, match="gyr"):
        filters.orientations(np.arange(3.0), np.full((3, 3), np.nan), np.ones((3, 3)), "mahony")
    with pytest.raises(hm.ParameterError, match="k_P"):
        mahony.MahonyFilter(k_P=-1.0)


def test_joint_angles_blocks_agree(softhand_finger, closure, monkeypatch):
    """Long logs are processed in blocks; the block size does not change the result."""
    t, q, _ = closure
    s = synthetic.imu_readings(softhand_finger, t, q, G, rng=5, **NOISE)
    Q = filters.orientations(t, s.gyr, s.acc, "vqf")
    whole = imu.joint_angles(softhand_finger, Q[:, 1:], base=False)
    monkeypatch.setattr(imu, "_BLOCK", 97)
    parts = imu.joint_angles(softhand_finger, Q[:, 1:], base=False)
    for name in ("theta", "q", "gravity", "orientations"):
        assert np.array_equal(getattr(whole, name), getattr(parts, name)), name


def test_rotate_matches_matrices(rng):
    R, q = _random_rotations(rng, 60)
    v = rng.normal(size=(60, 3))
    assert np.allclose(quaternion.rotate(q, v), np.einsum("nij,nj->ni", R, v), atol=1e-12)
    back = quaternion.rotate(q, v, inverse=True)
    assert np.allclose(back, np.einsum("nji,nj->ni", R, v), atol=1e-12)
    # one vector, many rotations (broadcast over the leading axes)
    Q = q.reshape(3, 20, 4)
    one = quaternion.rotate(Q, [0.0, 0.0, 1.0])
    assert one.shape == (3, 20, 3)
    assert np.allclose(one.reshape(60, 3), R[:, :, 2], atol=1e-12)


def test_rotation_round_trip_keeps_leading_shape(rng):
    _, q = _random_rotations(rng, 24)
    Q = q.reshape(2, 3, 4, 4)
    back = quaternion.as_quat(quaternion.as_rotation(Q), Q.shape[:-1])
    assert back.shape == Q.shape
    assert np.allclose(np.abs(np.sum(back * Q, axis=-1)), 1.0, atol=1e-12)
    M = quaternion.quat_to_matrix(Q)
    assert M.shape == (2, 3, 4, 3, 3)
    assert np.all(quaternion.matrix_to_quat(M)[..., 0] >= 0)


def test_twist_angle_is_exported():
    assert hm.sensing.twist_angle is quaternion.twist_angle is imu.twist_angle


def test_relative_twist_is_the_twist_of_the_relative_rotation(rng):
    _, a = _random_rotations(rng, 40)
    _, b = _random_rotations(rng, 40)
    axis = np.array([0.3, -1.0, 0.2])
    full = imu.twist_angle(quaternion.quat_multiply(quaternion.quat_conjugate(a), b), axis)
    assert np.allclose(quaternion.relative_twist(a, b, axis), full, atol=1e-12)
