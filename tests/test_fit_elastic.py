"""Calibration of any elastic field from a free closure: exact for linear springs and the
ligament, least squares for declared CustomField parameters, stops left out, noise,
parameters files, the calibrate command on the shipped OpenHand design."""

from __future__ import annotations

import numpy as np
import pytest

import handmodel as hm
from handmodel import cli, designs, modelfile
from handmodel.designs.softhand import DEFAULTS
from handmodel.estimation.fit_elastic import fit_elastic
from handmodel.sensing import synthetic
from handmodel.sensing.logs import write_log
from handmodel.sim import QuasiStaticSolver

G = (0.0, 0.0, -9.81)
ROOT = designs.URDF_DIR
#: The shipped OpenHand model file's springs and arms (urdf/openhand_finger.toml).
K, Q0, R = np.array([0.12, 0.08]), np.array([-0.2, -0.1]), np.array([0.010, 0.008])
F = np.linspace(0.5, 20.0, 300)


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) / np.asarray(b) - 1)))


@pytest.fixture(scope="module")
def openhand() -> hm.Finger:
    return hm.Finger.from_urdf(ROOT / "openhand_finger.urdf")


@pytest.fixture(scope="module")
def spring_closure(openhand):
    """A free closure from the open stop (the springs' negative rest angles hold the
    finger there until the tendon lifts it) to the closed stop."""
    eq = QuasiStaticSolver(openhand, hm.LinearSpring(K, Q0), R).free_closure(F, g=G)
    assert eq.converged.all() and np.all(eq.check())
    assert (eq.at_limit == -1).any(axis=0).all() and (eq.at_limit == 1).any()
    return eq


def _cubic(q, k, c):
    """A stiffening spring, nonlinear in c: E = k (exp(c q) - 1) / c [N m]."""
    return k * np.expm1(c * q) / c


def test_linear_spring_exact(openhand, spring_closure):
    cal = hm.calibrate_elastic(openhand, spring_closure.q, F, R, hm.LinearSpring([1.0, 1.0]), g=G)
    assert cal.method == "linear" and cal.fitted == ("k", "q0")
    assert _rel(cal.elastic.k, K) < 1e-6
    np.testing.assert_allclose(cal.elastic.q0, Q0, rtol=1e-6)
    assert cal.check() and cal.cost < 1e-20
    # the samples on a stop are exactly the ones left out
    np.testing.assert_array_equal(cal.used, spring_closure.at_limit == 0)
    # kept in, the stops' reactions spoil the fit: the exclusion is what makes it exact
    biased = fit_elastic(hm.LinearSpring([1.0, 1.0]), spring_closure.q, cal.target)
    assert _rel(biased.elastic.k, K) > 0.05


def test_linear_spring_one_parameter_held(openhand, spring_closure):
    q = spring_closure.q
    held_q0 = hm.calibrate_elastic(
        openhand, q, F, R, hm.LinearSpring([1.0, 1.0], Q0), g=G, fixed=("q0",)
    )
    assert held_q0.fitted == ("k",) and _rel(held_q0.elastic.k, K) < 1e-6
    held_k = hm.calibrate_elastic(openhand, q, F, R, hm.LinearSpring(K, 0.0), g=G, fixed=("k",))
    np.testing.assert_allclose(held_k.elastic.q0, Q0, rtol=1e-6)


def test_ligament_exact_and_same_as_calibrate(softhand_finger):
    t = np.linspace(0.0, 4.0, 400)
    f = 1.2 + 6.8 * np.sin(np.pi * t / 4.0) ** 2
    q = synthetic.free_closure(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    template = DEFAULTS.ligament().with_parameters(k=[1.0, 1.0, 1.0], P=[0.0, 0.0, 0.0])
    cal = hm.calibrate_elastic(softhand_finger, q, f, DEFAULTS.r, template, g=G)
    assert cal.method == "ligament" and isinstance(cal.elastic, hm.SoftHandLigament)
    assert _rel(cal.parameters["k"], DEFAULTS.k) < 1e-6
    assert _rel(cal.parameters["P"], DEFAULTS.P) < 1e-6
    ref = hm.calibrate(softhand_finger, q, f, DEFAULTS.r, R=DEFAULTS.R, beta=DEFAULTS.beta, g=G)
    np.testing.assert_allclose(cal.elastic.k, ref.k, rtol=1e-12)
    np.testing.assert_array_equal(cal.used, ref.used)


def test_custom_field_least_squares_exact(openhand):
    true = hm.CustomField(_cubic, 2, params={"k": [0.12, 0.07], "c": 1.3})
    eq = QuasiStaticSolver(openhand, true, R).free_closure(F, g=G)
    assert eq.converged.all()
    start = hm.CustomField(_cubic, 2, params={"k": [0.1, 0.1], "c": 0.5})
    cal = hm.calibrate_elastic(openhand, eq.q, F, R, start, g=G)
    assert cal.method == "least_squares" and cal.evaluations > 0
    assert _rel(cal.parameters["k"], [0.12, 0.07]) < 1e-6
    assert _rel(cal.parameters["c"], 1.3) < 1e-6
    assert cal.check()
    # the template is untouched; holding c at its true value fits k alone
    assert start.parameters["c"] == 0.5
    held = hm.calibrate_elastic(
        openhand, eq.q, F, R, start.with_parameters(c=1.3), g=G, fixed=("c",)
    )
    assert held.fitted == ("k",) and _rel(held.parameters["k"], [0.12, 0.07]) < 1e-6


def test_noisy_closures_within_tolerance(openhand, spring_closure):
    """2 mrad of posture noise and 1 % of tendon-force noise, samples within 5 mrad of a
    stop left out. Stated tolerance: k within 2 %, q0 within 0.01 rad, CustomField
    parameters within 3 %."""
    rng = np.random.default_rng(7)
    q = spring_closure.q + rng.normal(0.0, 2e-3, spring_closure.q.shape)
    f = F * (1 + rng.normal(0.0, 0.01, F.shape))
    cal = hm.calibrate_elastic(openhand, q, f, R, hm.LinearSpring([1.0, 1.0]), g=G, limit_tol=5e-3)
    assert _rel(cal.elastic.k, K) < 0.02
    assert np.max(np.abs(cal.elastic.q0 - Q0)) < 0.01
    assert cal.cost > 0
    true = hm.CustomField(_cubic, 2, params={"k": [0.12, 0.07], "c": 1.3})
    eq = QuasiStaticSolver(openhand, true, R).free_closure(F, g=G)
    qn = eq.q + rng.normal(0.0, 2e-3, eq.q.shape)
    start = hm.CustomField(_cubic, 2, params={"k": [0.1, 0.1], "c": 0.5})
    c = hm.calibrate_elastic(openhand, qn, f, R, start, g=G, limit_tol=5e-3)
    assert _rel(c.parameters["k"], [0.12, 0.07]) < 0.03
    assert _rel(c.parameters["c"], 1.3) < 0.03


def test_parameters_file_round_trip(tmp_path, openhand, spring_closure, softhand_finger):
    spring = hm.calibrate_elastic(openhand, spring_closure.q, F, R, hm.LinearSpring([1, 1]), g=G)
    path = modelfile.save_params(tmp_path / "spring.toml", spring.elastic, {"cost": spring.cost})
    back = modelfile.elastic_field(modelfile.load_params(path)["elastic"])
    assert isinstance(back, hm.LinearSpring)
    np.testing.assert_array_equal(back.k, spring.elastic.k)
    np.testing.assert_array_equal(back.q0, spring.elastic.q0)
    lig = DEFAULTS.ligament().with_parameters(k=[231.5, 339.25, 260.125], P=[0.7, 0.5, 0.6])
    back = modelfile.elastic_field(
        modelfile.load_params(modelfile.save_params(tmp_path / "lig.toml", lig))["elastic"]
    )
    np.testing.assert_array_equal(back.k, lig.k)
    np.testing.assert_array_equal(back.P, lig.P)
    # a CustomField is written by its function's import name (tests/test_modelfile_custom.py);
    # one without an importable name (a lambda) cannot be
    custom = hm.CustomField(lambda q, k, c: k * q, 2, params={"k": [0.1, 0.1], "c": 0.5})
    with pytest.raises(hm.ModelFileError, match="CustomField's function"):
        modelfile.save_params(tmp_path / "custom.toml", custom)
    assert not (tmp_path / "custom.toml").exists()


def test_errors_name_the_problem(openhand, spring_closure):
    q = spring_closure.q
    with pytest.raises(hm.CalibrationError, match="declares no parameters"):
        hm.calibrate_elastic(openhand, q, F, R, hm.CustomField(lambda q: q, 2), g=G)
    with pytest.raises(hm.ParameterError, match="no parameter 'kk'"):
        hm.calibrate_elastic(openhand, q, F, R, hm.LinearSpring([1, 1]), g=G, fixed=("kk",))
    with pytest.raises(hm.ParameterError, match="nothing to fit"):
        hm.calibrate_elastic(openhand, q, F, R, hm.LinearSpring([1, 1]), fixed=("k", "q0"))
    still = np.tile([0.4, 0.5], (50, 1))
    with pytest.raises(hm.CalibrationError, match="proximal.*does not move"):
        hm.calibrate_elastic(openhand, still, np.full(50, 5.0), R, hm.LinearSpring([1, 1]))
    with pytest.raises(hm.CalibrationError, match="cannot calibrate a str"):
        fit_elastic("spring", q, q)
    with pytest.raises(hm.ParameterError, match="no parameter 'x'"):
        hm.CustomField(_cubic, 2, params={"k": 1.0, "c": 1.0}).with_parameters(x=1.0)
    with pytest.raises(hm.ParameterError, match="non-finite"):
        hm.CustomField(_cubic, 2, params={"k": np.nan})
    # two parameters the log cannot tell apart: E = a b q
    twin = hm.CustomField(lambda q, a, b: a * b * q, 2, params={"a": 1.0, "b": 1.0})
    with pytest.raises(hm.CalibrationError, match="cannot be told apart"):
        hm.calibrate_elastic(openhand, q, F, R, twin, g=G)


def test_calibrate_command_on_the_openhand_design(tmp_path, openhand, spring_closure, capsys):
    """The shipped OpenHand model file, a synthetic free-closure log (encoders, motor
    current), the calibrate command: k and q0 back to 1e-6, then estimate with them."""
    model = modelfile.load(ROOT / "openhand_finger.toml")
    t = np.arange(len(F)) * 0.01
    log = synthetic.synthetic_log(
        openhand, t, spring_closure.q, F, G, motor=model.motor(), imus=False, encoders=True
    )
    src = write_log(tmp_path / "free.csv", log)
    out = tmp_path / "params.toml"
    toml = str(ROOT / "openhand_finger.toml")
    assert cli.main(["calibrate", "--model", toml, "--log", str(src), "--out", str(out)]) == 0
    assert "linear" in capsys.readouterr().out
    p = modelfile.load_params(out)
    assert p["elastic"]["type"] == "linear_spring"
    assert _rel(p["elastic"]["k"], K) < 1e-6
    np.testing.assert_allclose(p["elastic"]["q0"], Q0, rtol=1e-6)
    assert p["calibration"]["samples_used"] == [
        int(v) for v in (spring_closure.at_limit == 0).sum(0)
    ]
    forces = tmp_path / "forces.csv"
    args = ["estimate", "--model", toml, "--params", str(out), "--log", str(src), "--out"]
    assert cli.main([*args, str(forces)]) == 0
