"""Ligament calibration from a free closure: exact recovery, the paper's lattice, noise."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs.softhand import DEFAULTS
from handmodel.estimation.calibration import fit_ligament
from handmodel.sensing import filters, imu, synthetic

G = (0.0, 0.0, -9.81)


@pytest.fixture(scope="module")
def closure(softhand_finger):
    t = np.linspace(0.0, 4.0, 400)
    f = 1.2 + 6.8 * np.sin(np.pi * t / 4.0) ** 2
    q = synthetic.free_closure(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    return t, q, f


def _cal(finger, q, f, **kw):
    return hm.calibrate(
        finger, q, f, transmission=DEFAULTS.r, R=DEFAULTS.R, beta=DEFAULTS.beta, g=G, **kw
    )


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) / np.asarray(b) - 1)))


def test_fast_recovers_known_parameters(softhand_finger, closure):
    _, q, f = closure
    cal = _cal(softhand_finger, q, f, method="fast", min_angle=None)
    assert cal.used.all()
    assert _rel(cal.k, DEFAULTS.k) < 1e-6
    assert _rel(cal.P, DEFAULTS.P) < 1e-6
    assert cal.cost < 1e-20
    assert cal.check()
    assert isinstance(cal.elastic, hm.SoftHandLigament)
    assert np.allclose(cal.elastic.torque(q), cal.model)
    assert not cal.at_bound.any()


def test_other_parameters_recovered(softhand_finger, rng):
    """Exactness does not depend on the particular values: random k, P, no gravity."""
    k = rng.uniform(100, 900, 3)
    P = rng.uniform(0.1, 2.0, 3)
    el = DEFAULTS.ligament().with_parameters(k=k, P=P)
    top = el.torque(softhand_finger.upper) / np.asarray(DEFAULTS.r)
    f = np.linspace(0.05, 0.95 * top.min(), 300)
    q = synthetic.free_closure(softhand_finger, el, DEFAULTS.r, f, None)
    cal = hm.calibrate(softhand_finger, q, f, DEFAULTS.r, R=DEFAULTS.R, beta=DEFAULTS.beta, g=None)
    assert _rel(cal.k, k) < 1e-6
    assert _rel(cal.P, P) < 1e-6


def test_lattice_recovers_and_costs_no_less(softhand_finger, closure):
    """The paper's method (coarse lattice + L-BFGS-B) gets there too, never below the
    exact method's cost."""
    _, q, f = closure
    fast = _cal(softhand_finger, q, f)
    lat = _cal(softhand_finger, q, f, method="lattice", lattice=(3, 3))
    assert lat.evaluations > 9**3
    assert lat.lattice == (3, 3)
    assert lat.cost >= fast.cost
    assert _rel(lat.k, DEFAULTS.k) < 1e-3
    assert _rel(lat.P, DEFAULTS.P) < 1e-3
    assert lat.check()


def test_fast_is_the_bounded_optimum(softhand_finger, closure):
    """With the true P outside the bounds, the fit sits on the bound and matches an
    independent bounded solver (scipy least_squares on the residuals)."""
    from scipy.optimize import least_squares

    _, q, f = closure
    Pb = (0.0, 0.6)  # true P = 0.72, 0.51, 0.65: joints 0 and 2 are clipped
    cal = _cal(softhand_finger, q, f, P_bounds=Pb, min_angle=None)
    assert cal.at_bound.tolist() == [True, False, True]
    assert cal.P[0] == pytest.approx(0.6) and cal.P[2] == pytest.approx(0.6)
    target = cal.target
    base = DEFAULTS.ligament()

    def res(x):
        return (target - base.with_parameters(k=x[:3] * 1e3, P=x[3:]).torque(q)).ravel()

    x0 = np.concatenate([np.asarray(DEFAULTS.k) / 1e3, [0.5, 0.5, 0.5]])
    lo = [0, 0, 0, *[Pb[0]] * 3]
    hi = [30, 30, 30, *[Pb[1]] * 3]
    ref = least_squares(res, x0, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    ref_cost = float(np.sum(ref.fun**2))
    assert cal.cost <= ref_cost * (1 + 1e-9)
    assert cal.cost == pytest.approx(ref_cost, rel=1e-6)


def test_noisy_closure_within_tolerance(softhand_finger, closure):
    """The whole chain: synthetic IMUs with noise and bias, VQF, motor current with
    noise. Eq. 28 as printed (the default, every sample): k and P within 4 %; leaving
    out the samples at the joint-limit factor (``min_angle="auto"``) fits the truth
    better, within 2 %."""
    t, q, f = closure
    s = synthetic.imu_readings(
        softhand_finger, t, q, G, acc_noise=0.02, gyr_noise=0.002, gyr_bias=0.002, rng=11
    )
    post = imu.joint_angles(softhand_finger, filters.orientations(t, s.gyr, s.acc))
    motor = DEFAULTS.motor()
    current = synthetic.motor_current(f, motor, noise=0.002, rng=12)
    cal = _cal(softhand_finger, post.q, motor.force(current))
    assert cal.used.all()
    assert _rel(cal.k, DEFAULTS.k) < 0.04
    assert _rel(cal.P, DEFAULTS.P) < 0.04
    auto = _cal(softhand_finger, post.q, motor.force(current), min_angle="auto")
    assert 0.5 < auto.used.mean() < 1.0
    assert _rel(auto.k, DEFAULTS.k) < 0.02
    assert _rel(auto.P, DEFAULTS.P) < 0.02
    assert _rel(auto.k, DEFAULTS.k) < _rel(cal.k, DEFAULTS.k)
    assert cal.cost > 0
    # the paper reports a free-closure torque error below 0.1 N mm; the rms here
    assert np.all(cal.rms < 2e-3)


def _eq28_cost(finger, q, f, k, P) -> float:
    """Eq. (28) written out independently: sum over every sample of
    ||r f - E_{P,k}(q) - G(q)||^2 [N^2 m^2], with the ligament torque of NOTES.md,
    E_i(h) = 4 k_i R^2 [cos(beta) - cos(beta + h_i) + P_i] sin(beta + h_i) tanh(ks h_i)."""
    R, beta, ks = DEFAULTS.R, DEFAULTS.beta, DEFAULTS.ks
    k, P = np.asarray(k)[None], np.asarray(P)[None]
    E = 4 * k * R**2 * (np.cos(beta) - np.cos(beta + q) + P) * np.sin(beta + q)
    E = E * np.tanh(ks * q)
    y = np.asarray(DEFAULTS.r)[None] * f[:, None] - finger.gravity(q, G)
    return float(np.sum((y - E) ** 2))


@pytest.mark.parametrize("method", ["fast", "lattice"])
def test_default_is_eq28_as_printed(softhand_finger, closure, method):
    """Both methods by default minimise eq. (28) over every sample, including those
    near the joint limit: the reported cost is the independent eq. (28) over all
    samples at the fitted k, P, and it equals the optimum an independent bounded
    solver finds for that cost. The joint-limit filter (``min_angle="auto"``) fits
    another cost: its parameters cost more in eq. (28)."""
    from scipy.optimize import least_squares

    _, q, f = closure
    rng = np.random.default_rng(3)
    qn = q + rng.normal(scale=2e-3, size=q.shape)  # posture noise [rad]
    fn = f + rng.normal(scale=0.02, size=f.shape)  # tendon-force noise [N]
    assert np.any(qn < 3.0 / DEFAULTS.ks)  # samples the filter would drop
    cal = _cal(softhand_finger, qn, fn, method=method, lattice=(3, 3))
    assert cal.used.all() and cal.used.shape == q.shape
    cost = _eq28_cost(softhand_finger, qn, fn, cal.k, cal.P)
    assert cal.cost == pytest.approx(cost, rel=1e-9)

    def res(x):  # k in N/mm, as the lattice bounds
        R, beta, ks = DEFAULTS.R, DEFAULTS.beta, DEFAULTS.ks
        k, P = x[:3][None] * 1e3, x[3:][None]
        E = 4 * k * R**2 * (np.cos(beta) - np.cos(beta + qn) + P) * np.sin(beta + qn)
        y = np.asarray(DEFAULTS.r)[None] * fn[:, None] - softhand_finger.gravity(qn, G)
        return (y - E * np.tanh(ks * qn)).ravel()

    x0 = np.concatenate([np.asarray(DEFAULTS.k) / 1e3, DEFAULTS.P])
    ref = least_squares(res, x0, bounds=([0] * 6, [30] * 3 + [3] * 3), xtol=1e-15, ftol=1e-15)
    ref_cost = float(np.sum(ref.fun**2))
    assert cost == pytest.approx(ref_cost, rel=1e-6)
    assert cost <= ref_cost * (1 + 1e-9) or method == "lattice"
    filtered = _cal(softhand_finger, qn, fn, method=method, lattice=(3, 3), min_angle="auto")
    assert not filtered.used.all()
    assert _eq28_cost(softhand_finger, qn, fn, filtered.k, filtered.P) > cost * (1 + 1e-3)


def test_fig9_plot(softhand_finger, closure, tmp_path):
    pytest.importorskip("matplotlib")
    t, q, f = closure
    cal = _cal(softhand_finger, q, f)
    out = cal.plot(tmp_path / "fig9.png", time=t, names=softhand_finger.coordinate_names)
    assert out.stat().st_size > 1000
    assert "k [N/mm]" in cal.summary()


def test_uninformative_log(softhand_finger):
    q = np.tile([0.3, 0.3, 0.3], (50, 1))
    with pytest.raises(hm.CalibrationError, match="proximal.*sweeps"):
        _cal(softhand_finger, q, np.full(50, 5.0))


def test_argument_errors(softhand_finger, closure):
    _, q, f = closure
    with pytest.raises(hm.ParameterError, match="fast, lattice"):
        _cal(softhand_finger, q, f, method="grid")
    with pytest.raises(hm.ParameterError, match="k_bounds"):
        _cal(softhand_finger, q, f, k_bounds=(10.0, 1.0))
    with pytest.raises(hm.InputError, match="f"):
        _cal(softhand_finger, q, f[:-1])
    with pytest.raises(hm.ParameterError, match="lattice"):
        fit_ligament(q, q, R=0.01, beta=0.5, method="lattice", lattice=(1, 4))
