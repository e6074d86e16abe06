"""Elastic fields and transmission: eq. (24)-(25) in the conventions of the notes."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand

P = softhand.DEFAULTS


def test_ligament_equals_paper_eq25_in_relative_angles(rng):
    lig = P.ligament()
    h = rng.uniform(0, np.pi / 4, size=(100, 3))
    paper = softhand.closed_form_ligament(2 * h, P.k, P.P, P.R, P.beta, P.ks)
    np.testing.assert_allclose(lig.torque(h), paper, rtol=1e-14, atol=0)


def test_ligament_is_energy_gradient_times_limit_factor(rng):
    """E_i / tanh(ks h_i) = dU/dh_i with U = k dl^2 / 2, dl = 2R[cos b - cos(b + h) + P]."""
    lig = P.ligament()
    h = rng.uniform(0.05, np.pi / 4, size=3)
    step = 1e-6

    def energy(x):
        return 0.5 * lig.k * lig.elongation(x) ** 2

    grad = (energy(h + step) - energy(h - step)) / (2 * step)
    np.testing.assert_allclose(lig.torque(h) / np.tanh(P.ks * h), grad, rtol=1e-8)


def test_ligament_stretches_as_the_finger_flexes(rng):
    lig = P.ligament()
    h = np.linspace(0, np.pi / 4, 20)[:, None] * np.ones(3)
    assert np.all(np.diff(lig.elongation(h), axis=0) > 0)
    np.testing.assert_allclose(lig.elongation(np.zeros(3)), 2 * lig.R * lig.P)


@pytest.mark.parametrize(
    "field",
    [
        P.ligament(),
        hm.LinearSpring([0.02, 0.03, 0.01], q0=[0.1, 0.0, -0.1]),
        hm.CustomField(lambda q: 0.01 * np.sin(q) + 0.002 * q**3, n=3),
    ],
)
def test_stiffness_matches_central_differences(field, rng):
    q = rng.uniform(0.05, 0.7, size=(4, 3))
    step = 1e-6
    K = field.stiffness(q)
    for i in range(3):
        e = np.zeros(3)
        e[i] = step
        fd = (field.torque(q + e) - field.torque(q - e)) / (2 * step)
        np.testing.assert_allclose(K[:, :, i], fd, rtol=1e-6, atol=1e-10)


def test_scalar_parameters_broadcast_over_coordinates():
    lig = hm.SoftHandLigament(k=300.0, P=0.5, R=0.008, beta=0.4)
    q = np.array([0.1, 0.2, 0.3, 0.4])
    one = [hm.SoftHandLigament(300.0, 0.5, 0.008, 0.4).torque(np.array([x]))[0] for x in q]
    np.testing.assert_allclose(lig.torque(q), one)


def test_ligament_parameter_errors():
    with pytest.raises(hm.ParameterError, match="k must be >= 0"):
        hm.SoftHandLigament(k=[-1.0, 1.0], P=0.5, R=0.01, beta=0.3)
    with pytest.raises(hm.ParameterError, match="envelope radius R"):
        hm.SoftHandLigament(k=1.0, P=0.5, R=0.0, beta=0.3)
    with pytest.raises(hm.ParameterError, match="inconsistent lengths"):
        hm.SoftHandLigament(k=[1.0, 2.0], P=[0.1, 0.2, 0.3], R=0.01, beta=0.3)
    with pytest.raises(hm.ParameterError, match="non-finite"):
        hm.SoftHandLigament(k=np.nan, P=0.5, R=0.01, beta=0.3)
    with pytest.raises(hm.ParameterError, match="ks"):
        hm.SoftHandLigament(k=1.0, P=0.5, R=0.01, beta=0.3, ks=0.0)


def test_ligament_rejects_wrong_shape():
    with pytest.raises(hm.InputError, match=r"shape \(3,\)"):
        P.ligament().torque([0.1, 0.2])


def test_transmission_and_motor():
    tr = hm.Transmission([0.008, 0.007, 0.006])
    np.testing.assert_allclose(tr.torque(10.0), [0.08, 0.07, 0.06])
    np.testing.assert_allclose(
        tr.torque(np.array([1.0, 2.0])), [[0.008, 0.007, 0.006], [0.016, 0.014, 0.012]]
    )
    motor = hm.Motor(alpha=20.0, offset=0.05)
    np.testing.assert_allclose(motor.force(motor.current([3.0, 7.5])), [3.0, 7.5])
    assert motor.force(0.55) == pytest.approx(10.0)
    with pytest.raises(hm.ParameterError, match="alpha"):
        hm.Motor(alpha=0.0)
    with pytest.raises(hm.ParameterError, match="moment arms"):
        hm.Transmission([])
