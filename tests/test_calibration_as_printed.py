"""Calibration as printed: eq. (27) through ``ahrs`` with k_I = 0, eq. (28) over every
sample by default, from the API and from ``handmodel calibrate``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import handmodel as hm
from handmodel import cli, modelfile, sensing
from handmodel.designs.softhand import DEFAULTS
from handmodel.sensing import filters, logs, mahony, quaternion, synthetic

G = (0.0, 0.0, -9.81)
RATE = 100.0  # [Hz]
MODEL = Path(__file__).resolve().parent.parent / "urdf" / "softhand_finger.toml"
NOISE = {"acc_noise": 0.02, "gyr_noise": 0.002, "gyr_bias": 0.004}


@pytest.fixture(scope="module")
def stream(softhand_finger):
    """A 3 s free closure at 100 Hz: time, true coordinates, tendon force and noisy
    IMU readings with gyroscope bias (so that the integral gain matters)."""
    t = np.arange(0.0, 3.0, 1 / RATE)
    f = 1.2 + 6.8 * np.sin(np.pi * t / 3.0) ** 2
    q = synthetic.free_closure(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, f, G)
    s = synthetic.imu_readings(softhand_finger, t, q, G, rng=4, **NOISE)
    return t, q, f, s


def _angle(a, b) -> float:
    """Largest rotation angle [rad] between two quaternion arrays."""
    d = quaternion.quat_multiply(quaternion.quat_conjugate(a), b)
    return float(np.max(np.linalg.norm(quaternion.quat_log(d), axis=-1)))


def _eq27(s, t, k_I: float):
    """This package's filter with the first-order step of eq. (27)."""
    dt = np.concatenate([[t[1] - t[0]], np.diff(t)])
    Q, B = mahony.MahonyFilter(k_P=1.0, k_I=k_I, integration="euler").run(s.gyr, s.acc, dt)
    return Q, B


def test_ahrs_runs_eq27_as_printed_by_default(stream):
    """``--filter ahrs`` (``orientations(..., "ahrs")``) is eq. (27) as printed: the
    same orientations as this package's first-order Mahony filter with k_I = 0, to
    round-off, on a noisy stream with gyroscope bias; not those with k_I = 0.3."""
    pytest.importorskip("ahrs")
    t, _, _, s = stream
    ref = filters.orientations(t, s.gyr, s.acc, "ahrs")
    explicit = filters.orientations(t, s.gyr, s.acc, "ahrs", k_I=0.0)
    np.testing.assert_array_equal(ref, explicit)
    Q0, B0 = _eq27(s, t, 0.0)
    assert np.all(B0 == 0.0)  # no bias estimate: the proportional correction only
    assert _angle(Q0, ref) < 1e-10
    Q3, _ = _eq27(s, t, 0.3)
    assert _angle(Q3, ref) > 1e-5  # the integral term would be visible


def test_ahrs_takes_any_gains(stream):
    """Gains that ahrs' constructor refuses (zero) or accepts (positive) both run, and
    match this package's filter; negative gains are refused, naming the gain."""
    pytest.importorskip("ahrs")
    t, _, _, s = stream
    for k_P, k_I in ((0.0, 0.0), (2.0, 0.3)):
        ref = filters.orientations(t, s.gyr, s.acc, "ahrs", k_P=k_P, k_I=k_I)
        dt = np.concatenate([[t[1] - t[0]], np.diff(t)])
        own, _ = mahony.MahonyFilter(k_P, k_I, integration="euler").run(s.gyr, s.acc, dt)
        assert _angle(own, ref) < 1e-10
    with pytest.raises(hm.ParameterError, match="k_I"):
        filters.orientations(t, s.gyr, s.acc, "ahrs", k_I=-0.1)


def test_mahony_default_gains_unchanged(stream):
    """This package's filter still estimates the gyroscope bias by default."""
    t, _, _, s = stream
    dt = np.concatenate([[t[1] - t[0]], np.diff(t)])
    own, _ = mahony.MahonyFilter(1.0, 0.3).run(s.gyr, s.acc, dt)
    np.testing.assert_array_equal(filters.orientations(t, s.gyr, s.acc, "mahony"), own)


def test_calibrate_command_is_eq28_with_ahrs(tmp_path, softhand_finger, stream, capsys):
    """``handmodel calibrate --filter ahrs``: every sample enters the fit (eq. 28 as
    printed, the default), and the written k, P are those of the same chain run
    through the API; ``--min-angle auto`` leaves the samples near the limit out."""
    pytest.importorskip("ahrs")
    t, q, f, _ = stream
    motor = DEFAULTS.motor()
    log = synthetic.synthetic_log(softhand_finger, t, q, f, G, motor=motor, rng=4, **NOISE)
    src = logs.write_log(tmp_path / "free.csv", log)
    out = tmp_path / "params.toml"
    args = ["calibrate", "--model", str(MODEL), "--log", str(src), "--filter", "ahrs"]
    assert cli.main([*args, "--out", str(out)]) == 0
    capsys.readouterr()
    p = modelfile.load_params(out)
    assert p["calibration"]["posture"] == "imu:ahrs"
    assert p["calibration"]["samples_used"] == [len(t)] * 3
    model = modelfile.load(MODEL)
    read = hm.read_log(src)
    meas = sensing.measurements(
        softhand_finger, read, motor=model.motor(), g_base=model.gravity, filter="ahrs"
    )
    el = model.elastic_params
    cal = hm.calibrate(
        softhand_finger, meas.q, meas.f, model.r, R=el["R"], beta=el["beta"], ks=el["ks"],
        g=meas.g,
    )  # fmt: skip
    assert cal.used.all()
    np.testing.assert_allclose(p["elastic"]["k"], cal.k, rtol=1e-9)
    np.testing.assert_allclose(p["elastic"]["P"], cal.P, rtol=1e-9)
    auto = tmp_path / "auto.toml"
    assert cli.main([*args, "--out", str(auto), "--min-angle", "auto"]) == 0
    used = modelfile.load_params(auto)["calibration"]["samples_used"]
    assert all(u < len(t) for u in used)
