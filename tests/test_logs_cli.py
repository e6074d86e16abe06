"""Log format, model files, and the calibrate / estimate / info commands end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import HANDS, requires_hands

import handmodel as hm
from handmodel import cli, modelfile
from handmodel.designs.softhand import DEFAULTS
from handmodel.estimation.estimator import METHODS
from handmodel.sensing import logs, synthetic

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "urdf" / "softhand_finger.toml"
G = (0.0, 0.0, -9.81)
RATE = 100.0


# ---------------------------------------------------------------------- a good log
GOOD = """# rig: bench 2
time [s],current [A],theta1 [rad],theta2 [rad],theta3 [rad]
0.00,0.10,0.10,0.20,0.30
0.01,0.11,0.11,0.21,0.31
0.02,0.12,0.12,0.22,0.32
"""


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_good_csv(tmp_path):
    log = logs.read_log(_write(tmp_path, GOOD))
    assert log.n_samples == 3
    assert np.allclose(log.time, [0, 0.01, 0.02])
    assert np.allclose(log.current, [0.10, 0.11, 0.12])
    assert log.theta.shape == (3, 3) and log.force is None and log.acc is None
    assert log.meta == {"rig": "bench 2"}


def test_units_are_converted(tmp_path):
    text = GOOD.replace("time [s]", "time [ms]").replace("theta2 [rad]", "theta2 [deg]")
    text = text.replace("current [A]", "current [mA]")
    log = logs.read_log(_write(tmp_path, text))
    assert np.allclose(log.time, [0, 1e-5, 2e-5])
    assert np.allclose(log.current, [1e-4, 1.1e-4, 1.2e-4])
    assert np.allclose(log.theta[:, 1], np.radians([0.20, 0.21, 0.22]))


def _imu_log(finger, n=20):
    t = np.arange(n) / RATE
    q = np.linspace([0.1, 0.1, 0.1], [0.3, 0.4, 0.5], n)
    return synthetic.synthetic_log(finger, t, q, np.full(n, 5.0), G, encoders=True)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_round_trip(softhand_finger, tmp_path, suffix):
    log = _imu_log(softhand_finger)
    p = logs.write_log(tmp_path / f"log{suffix}", log, {"note": "synthetic"})
    back = logs.read_log(p)
    for name in ("time", "force", "acc", "gyr", "theta"):
        assert np.array_equal(getattr(back, name), getattr(log, name)), name
    assert back.imus == (0, 1, 2, 3)
    assert back.meta["note"] == "synthetic"


# ---------------------------------------------------------------------- bad files
BAD = {
    "missing time": (
        GOOD.replace("time [s]", "stamp [s]"),
        "time",
        None,
        "missing column 'time",
    ),
    "no effort": (
        GOOD.replace("current [A]", "voltage [V]"),
        "current",
        None,
        "current \\[A\\]' or 'force",
    ),
    "non-monotonic time": (
        GOOD.replace("0.02,0.12", "0.01,0.12"),
        "time",
        3,
        "does not increase",
    ),
    "nan": (GOOD.replace("0.11,0.11", "nan,0.11"), "current", 2, "not a finite"),
    "inf": (GOOD.replace("0.32", "inf"), "theta3", 3, "not a finite"),
    "wrong unit": (GOOD.replace("time [s]", "time [kg]"), "time", None, "\\[kg\\].*\\[s\\]"),
    "no unit": (GOOD.replace("current [A]", "current"), "current", None, "name \\[unit\\]"),
    "text cell": (GOOD.replace("0.21", "abc"), "theta2", 2, "'abc' is not a number"),
    "ragged row": (GOOD.replace("0.12,0.22,0.32", "0.12,0.22"), None, 3, "has 4 fields"),
    "duplicate": (GOOD.replace("theta3 [rad]", "theta2 [rad]"), "theta2", None, "duplicate"),
    "theta gap": (GOOD.replace("theta2 [rad]", "theta4 [rad]"), "theta2", None, "theta1"),
    "header only": (
        GOOD.split("\n")[0] + "\n" + GOOD.split("\n")[1] + "\n",
        None,
        None,
        "no data",
    ),
    "empty": ("# nothing\n", None, None, "no header"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_csv_names_column_and_row(tmp_path, case):
    text, column, row, message = BAD[case]
    p = _write(tmp_path, text)
    with pytest.raises(hm.LogFormatError, match=message) as info:
        logs.read_log(p)
    err = info.value
    assert err.path == str(p)
    assert err.column == column
    assert err.row == row
    assert str(p) in str(err)
    if column:
        assert repr(column) in str(err)
    if row:
        assert f"row {row}" in str(err)


def test_incomplete_imu(softhand_finger, tmp_path):
    p = logs.write_log(tmp_path / "imu.csv", _imu_log(softhand_finger))
    lines = p.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("time"))
    cols = lines[k].split(",")
    drop = cols.index("imu2_gyr_z [rad/s]")
    for i in range(k, len(lines)):
        cells = lines[i].split(",")
        del cells[drop]
        lines[i] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(hm.LogFormatError, match="IMU 2 is incomplete") as info:
        logs.read_log(p)
    assert info.value.column == "imu2_gyr_z"


def test_log_must_cover_the_finger(softhand_finger, tmp_path):
    text = GOOD.replace(",theta3 [rad]", "").replace(",0.30\n", "\n")
    text = text.replace(",0.31\n", "\n").replace(",0.32\n", "\n")
    log = logs.read_log(_write(tmp_path, text))
    with pytest.raises(hm.LogFormatError, match="3 phalanges") as info:
        log.check_for(softhand_finger)
    assert info.value.column == "theta3"


def test_bad_npz(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, data=np.zeros((3, 2)))
    with pytest.raises(hm.LogFormatError, match="'columns'"):
        logs.read_log(p)
    np.savez(p, columns=np.array(["time [s]", "force [N]"]), data=np.array([[0, 1], [0, np.nan]]))
    with pytest.raises(hm.LogFormatError) as info:
        logs.read_log(p)
    assert (info.value.column, info.value.row) == ("force", 2)


def test_missing_file(tmp_path):
    with pytest.raises(hm.LogFormatError, match="no such file"):
        logs.read_log(tmp_path / "absent.csv")


def test_write_is_atomic(tmp_path, monkeypatch):
    """A failure while writing leaves the previous file intact and no temporary file."""
    target = tmp_path / "out.csv"
    target.write_text("previous\n")

    def boom(fh, arr, **kw):
        fh.write("0,1\n0,")  # half a table, then the crash
        raise RuntimeError("disk full")

    monkeypatch.setattr(np, "savetxt", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        logs.write_table(target, ["time [s]", "force [N]"], np.zeros((4, 2)))
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    # and a fresh target is not created at all
    with pytest.raises(RuntimeError):
        logs.write_table(tmp_path / "new.csv", ["time [s]", "force [N]"], np.zeros((4, 2)))
    assert not (tmp_path / "new.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


# ---------------------------------------------------------------------- model files
def test_bundled_model_file_matches_defaults():
    model = modelfile.load(MODEL)
    assert model.urdf == (ROOT / "urdf" / "softhand_finger.urdf").resolve()
    el = model.elastic()
    ref = DEFAULTS.ligament()
    for name in ("k", "P", "R", "beta"):
        assert np.allclose(getattr(el, name), getattr(ref, name)), name
    assert el.ks == ref.ks
    assert np.allclose(model.transmission().r, DEFAULTS.r)
    assert model.motor().alpha == DEFAULTS.alpha
    finger = model.finger()
    assert finger.name == "softhand_finger" and finger.m == 3
    est = model.estimator(finger=finger)
    q = np.array([0.3, 0.4, 0.5])
    assert np.allclose(est.build(q, 5.0).tau, np.asarray(DEFAULTS.r) * 5.0 - ref.torque(q))
    assert np.allclose(
        est.build(q, 5.0, G).tau,
        np.asarray(DEFAULTS.r) * 5.0 - ref.torque(q) - finger.gravity(q, G),
    )


def test_model_file_round_trip(tmp_path):
    model = modelfile.load(MODEL)
    contact = {"point": (0.004, 0.0, 0.001), "direction": (0.0, 0.0, 1.0)}
    model = modelfile.ModelFile(
        **{
            **{f: getattr(model, f) for f in model.__dataclass_fields__},
            "contacts": {"softhand_finger_distal_link": contact},
            "locked": {},
        }
    )
    p = model.save(tmp_path / "sub" / "m.toml")
    back = modelfile.load(p)
    assert back.urdf == model.urdf
    assert back.r == model.r and back.alpha == model.alpha
    assert back.elastic_params == model.elastic_params
    f = back.finger()
    assert np.allclose(f.contacts[2].point, contact["point"])


@pytest.mark.parametrize(
    "text, message",
    [
        ("[transmission]\nr = [0.01]\n", "urdf ="),
        ('[model]\nurdf = "x.urdf"\n[extras]\na = 1\n', "unknown table"),
        ('[model]\nurdf = "x.urdf"\ncolour = 1\n', "unknown key"),
        ('[model]\nurdf = "x.urdf"\n[elastic]\ntype = "magic"\n', "'magic' is not known"),
        ('[model]\nurdf = "x.urdf"\n[elastic]\nk = [1.0]\n', "missing P, R, beta"),
        ('[model]\nurdf = "x.urdf"\n[motor]\nalpha = -2.0\n', "alpha must be > 0"),
        ('[model]\nurdf = "x.urdf"\n[contacts.a]\npoint = [0, 0, 0]\n', "contacts.a"),
        ("[model\n", "not valid TOML"),
    ],
)
def test_bad_model_files(tmp_path, text, message):
    p = _write(tmp_path, text, "m.toml")
    with pytest.raises(hm.ModelFileError, match=message):
        modelfile.load(p)


def test_model_file_missing_urdf(tmp_path):
    p = _write(tmp_path, '[model]\nurdf = "nowhere.urdf"\n', "m.toml")
    with pytest.raises(hm.ModelFileError, match="nowhere.urdf does not exist"):
        modelfile.load(p).finger()


# ---------------------------------------------------------------------- commands
@pytest.fixture(scope="module")
def scenario(tmp_path_factory, softhand_finger):
    """Synthetic free-closure and grasp logs with IMUs (noisy) and motor current."""
    out = tmp_path_factory.mktemp("logs")
    el, r, motor = DEFAULTS.ligament(), DEFAULTS.r, DEFAULTS.motor()
    noise = {"acc_noise": 0.02, "gyr_noise": 0.002, "gyr_bias": 0.002}
    t = np.arange(0.0, 4.0, 1 / RATE)
    f = 1.2 + 6.8 * np.sin(np.pi * t / 4.0) ** 2
    q = synthetic.free_closure(softhand_finger, el, r, f, G)
    log = synthetic.synthetic_log(softhand_finger, t, q, f, G, motor=motor, rng=1, **noise)
    logs.write_log(out / "free.csv", log)
    t = np.arange(0.0, 2.0, 1 / RATE)
    f = np.minimum(1.2 + 6.8 * t / 0.8, 8.0)
    ramp = np.clip((t - 1.0) / 0.6, 0.0, 1.0)
    lam = (ramp * ramp * (3 - 2 * ramp))[:, None] * np.array([0.4, 0.25, 0.15])
    q = synthetic.loaded_trajectory(softhand_finger, el, r, f, lam, G)
    log = synthetic.synthetic_log(softhand_finger, t, q, f, G, motor=motor, rng=2, **noise)
    logs.write_log(out / "grasp.csv", log)
    clean = synthetic.synthetic_log(softhand_finger, t, q, f, G, motor=motor)
    logs.write_log(out / "grasp_clean.csv", clean)
    return out, lam, q


def test_calibrate_command(scenario, capsys):
    out, _, _ = scenario
    params = out / "params.toml"
    rc = cli.main(
        ["calibrate", "--model", str(MODEL), "--log", str(out / "free.csv"), "--out", str(params)]
    )
    assert rc == 0
    assert "wrote" in capsys.readouterr().out
    p = modelfile.load_params(params)
    assert np.max(np.abs(np.array(p["elastic"]["k"]) / DEFAULTS.k - 1)) < 0.05
    assert np.max(np.abs(np.array(p["elastic"]["P"]) / DEFAULTS.P - 1)) < 0.05
    assert p["calibration"]["samples"] == 400
    assert p["calibration"]["method"] == "fast"


@pytest.mark.parametrize("log_name, tol", [("grasp_clean.csv", 0.01), ("grasp.csv", 0.02)])
def test_estimate_command_recovers_forces(scenario, capsys, log_name, tol):
    """Log -> filter -> q, current -> f -> estimate: within tol [N] of the truth
    (noise-free IMUs: 0.01 N; IMUs with noise and gyroscope bias: 0.02 N), on the samples
    where every joint is past the ligament's joint-limit factor tanh(ks h) (h > 3/ks):
    near h = 0 that factor makes E(q), hence the force, steeper than any IMU is
    accurate. The log's forces satisfy H1*/H2*: ``--method paper`` (not the default
    on logs) recovers them."""
    out, lam, q = scenario
    forces = out / f"forces_{log_name}"
    argv = ["estimate", "--model", str(MODEL), "--log", str(out / log_name), "--out"]
    rc = cli.main([*argv, str(forces), "--method", "paper"])
    assert rc == 0
    table = logs.read_table(forces)
    est = np.column_stack([table.column(f"lambda{j}") for j in (1, 2, 3)])
    assert est.shape == lam.shape
    assert np.all(table.column("valid") == 1)
    away = np.all(q > 3 / DEFAULTS.ks, axis=1)
    assert away.mean() > 0.8
    assert np.max(np.abs(est - lam)[away]) < tol
    assert "lambda" in table.meta and table.units[table.names.index("lambda1")] == "N"


def test_estimate_keeps_and_flags_invalid_rows(tmp_path):
    """Samples out of the joint limits are written, flagged invalid, not dropped."""
    n = 10
    theta = np.tile([0.6, 0.8, 1.0], (n, 1))
    theta[3:5, 0] = 2.5  # relative angle beyond 2 x pi/4: out of limits
    log = logs.Log(time=np.arange(n) * 0.01, force=np.full(n, 6.0), theta=theta)
    src = logs.write_log(tmp_path / "enc.csv", log)
    dst = tmp_path / "forces.csv"
    rc = cli.main(["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)])
    assert rc == 0
    table = logs.read_table(dst)
    assert len(table.data) == n
    assert table.column("valid").tolist() == [1, 1, 1, 0, 0, 1, 1, 1, 1, 1]
    assert table.column("out_of_limits")[3:5].tolist() == [1, 1]


def test_estimate_error_leaves_no_output(tmp_path, capsys):
    bad = _write(tmp_path, GOOD.replace("0.21", "abc"))
    dst = tmp_path / "forces.csv"
    rc = cli.main(["estimate", "--model", str(MODEL), "--log", str(bad), "--out", str(dst)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "column 'theta2'" in err and "row 2" in err
    assert not dst.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]


def test_estimate_needs_params_or_elastic(tmp_path, capsys):
    m = _write(tmp_path, f'[model]\nurdf = "{ROOT / "urdf" / "softhand_finger.urdf"}"\n'
               "[transmission]\nr = [0.008, 0.008, 0.008]\n", "m.toml")  # fmt: skip
    src = _write(tmp_path, GOOD.replace("current [A]", "force [N]"))
    rc = cli.main(["estimate", "--model", str(m), "--log", str(src), "--out", "x.csv"])
    assert rc == 2
    assert "--params" in capsys.readouterr().err


@pytest.mark.parametrize("target", ["softhand_finger.toml", "softhand_finger.urdf"])
def test_info_command(capsys, target):
    assert cli.main(["info", str(ROOT / "urdf" / target)]) == 0
    out = capsys.readouterr().out
    for link in ("proximal", "middle", "distal"):
        assert f"softhand_finger_{link}_link" in out
    assert "_mimic = 1 * softhand_finger_proximal_joint" in out
    assert "contact point" in out


def test_calibrate_command_lattice_and_plot(scenario, tmp_path):
    pytest.importorskip("matplotlib")
    out, _, _ = scenario
    params, png = tmp_path / "p.toml", tmp_path / "fig9.png"
    rc = cli.main(
        ["calibrate", "--model", str(MODEL), "--log", str(out / "free.csv"), "--out",
         str(params), "--method", "lattice", "--filter", "mahony", "--plot", str(png),
         "--min-angle", "0.05"]
    )  # fmt: skip
    assert rc == 0
    p = modelfile.load_params(params)
    assert p["calibration"]["method"] == "lattice"
    assert p["calibration"]["posture"] == "imu:mahony"
    used = p["calibration"]["samples_used"]
    assert len(used) == 3 and all(100 < u < 400 for u in used)
    assert np.max(np.abs(np.array(p["elastic"]["k"]) / DEFAULTS.k - 1)) < 0.05
    assert png.stat().st_size > 1000


def test_calibrate_rejects_bad_min_angle(scenario, capsys):
    out, _, _ = scenario
    args = ["calibrate", "--model", str(MODEL), "--log", str(out / "free.csv")]
    rc = cli.main([*args, "--out", str(out / "x.toml"), "--min-angle", "small"])
    assert rc == 2
    assert "--min-angle" in capsys.readouterr().err
    assert not (out / "x.toml").exists()


def test_calibrate_needs_ligament_geometry(tmp_path, capsys):
    m = _write(tmp_path, f'[model]\nurdf = "{ROOT / "urdf" / "softhand_finger.urdf"}"\n', "m.toml")
    src = _write(tmp_path, GOOD)
    rc = cli.main(["calibrate", "--model", str(m), "--log", str(src), "--out", "p.toml"])
    assert rc == 2
    assert "softhand_ligament" in capsys.readouterr().err


@requires_hands()
def test_info_command_on_a_hand(capsys):
    urdf = HANDS / "soft_hand_description" / "soft_hand.urdf"
    assert cli.main(["info", str(urdf), "--package-dir", str(HANDS)]) == 0
    out = capsys.readouterr().out
    assert "a hand with 5 finger(s)" in out
    for name in ("thumb", "index", "middle", "ring", "little"):
        assert f"finger {name!r}" in out
    assert "soft_hand_synergy_joint = 0" in out


# ---------------------------------------------------------------------- commands
def test_every_command_module_registers_its_command():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"calibrate", "estimate", "info", "demo", "reproduce", "view"} <= set(sub.choices)
    assert "handmodel.cli.sensing" not in cli.COMMAND_MODULES


@pytest.mark.parametrize("method", METHODS)
def test_estimate_offers_every_method(tmp_path, method):
    """``--method`` lists every estimation method, and each one writes a forces file."""
    n = 5
    log = logs.Log(
        time=np.arange(n) * 0.01, force=np.full(n, 6.0), theta=np.tile([0.6, 0.8, 1.0], (n, 1))
    )
    src = logs.write_log(tmp_path / "enc.csv", log)
    dst = tmp_path / "forces.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)]
    argv += ["--method", method]
    if method == "friction_cone":
        assert cli.main(argv) == 2 and not dst.exists()  # says: give the coefficient
        argv += ["--friction", "0.5"]
    assert cli.main(argv) == 0
    table = logs.read_table(dst)
    assert len(table.data) == n and table.meta["method"] == method
