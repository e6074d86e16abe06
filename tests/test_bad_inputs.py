"""Bad input gets the library's own error naming the culprit, never a foreign exception,
never a silently changed value, never a non-finite value marked valid: logs, model
files, estimator arguments and the command line."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

import handmodel as hm
from handmodel import cli, modelfile
from handmodel.designs.softhand import DEFAULTS
from handmodel.sensing import MahonyFilter, TableLimits, logs

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "urdf" / "softhand_finger.toml"
URDF = ROOT / "urdf" / "softhand_finger.urdf"
HEAD = "time [s],force [N],theta1 [rad],theta2 [rad],theta3 [rad]\n"
ROWS = "0.00,6,0.5,0.6,0.7\n0.01,6,0.5,0.6,0.7\n"


def _csv(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


def _npz(tmp_path, name="log.npz", **arrays):
    p = tmp_path / name
    with open(p, "wb") as fh:
        np.savez(fh, **arrays)
    return p


COLS = np.array(["time [s]", "force [N]", "theta1 [rad]", "theta2 [rad]", "theta3 [rad]"])
DATA = np.array([[0.0, 6, 0.5, 0.6, 0.7], [0.01, 6, 0.5, 0.6, 0.7]])


# ---------------------------------------------------------------------- CSV logs
@pytest.mark.parametrize(
    "body, column, row",
    [
        ("0.00,6,0.5,0.6,0.7\n   \n0.01,6,0.5,0.6,0.7\n", "time", 2),  # blanks only
        ("0.00,6,0.5,0.6,0.7\n0.01,1_000,0.5,0.6,0.7\n", "force", 2),
        ("0.00,6,0.5,0.6,0.7\n0.01,6,\u0661,0.6,0.7\n", "theta1", 2),  # Arabic-Indic 1
        ("0.00,6,0.5,0.6,0.7\n0.01,6,0.5,0x10,0.7\n", "theta2", 2),
    ],
)
def test_csv_bad_cells_name_row_and_column(tmp_path, body, column, row):
    with pytest.raises(hm.LogFormatError) as e:
        logs.read_log(_csv(tmp_path, HEAD + body))
    assert (e.value.column, e.value.row) == (column, row)
    assert f"column {column!r}" in str(e.value) and f"row {row}" in str(e.value)


def test_csv_with_utf8_bom_is_read(tmp_path):
    log = logs.read_log(_csv(tmp_path, "\ufeff" + HEAD + ROWS))
    assert log.n_samples == 2 and np.allclose(log.theta[0], [0.5, 0.6, 0.7])


@pytest.mark.parametrize(
    "first, second",
    [("theta1", "theta01"), ("theta2", "theta002")],
)
def test_duplicate_encoder_channels_name_both(tmp_path, first, second):
    text = HEAD.replace("\n", f",{second} [rad]\n") + ROWS.replace("\n", ",0.1\n")
    with pytest.raises(hm.LogFormatError, match=f"'{first}' and '{second}'"):
        logs.read_log(_csv(tmp_path, text))


def test_duplicate_imu_channels_name_both(tmp_path):
    cols = [f"imu1_{k}_{a}" for k in ("acc", "gyr") for a in "xyz"] + ["imu01_acc_x"]
    header = "time [s],force [N]," + ",".join(f"{c} [-]" for c in cols) + "\n"
    row = ",".join(["0"] * (len(cols) + 2)) + "\n"
    with pytest.raises(hm.LogFormatError, match="'imu1_acc_x' and 'imu01_acc_x'"):
        logs.read_log(_csv(tmp_path, header + row))


def test_huge_channel_index_is_refused_before_any_allocation(tmp_path):
    text = "time [s],force [N],theta100000000 [rad]\n0,6,0.5\n"
    with pytest.raises(hm.LogFormatError, match="above the limit of 256") as e:
        logs.read_log(_csv(tmp_path, text))
    assert e.value.column == "theta100000000"
    big = "time [s],force [N]," + ",".join(f"theta{j} [rad]" for j in range(1, 301)) + "\n"
    big += ",".join(["0"] * 302) + "\n"
    p = _csv(tmp_path, big, "wide.csv")
    with pytest.raises(hm.LogFormatError, match="limit of 256"):
        logs.read_log(p)
    log = logs.read_log(p, limits=TableLimits(max_channel=300))  # overridable
    assert log.theta.shape == (1, 300)


@pytest.mark.parametrize(
    "limits, message",
    [
        (TableLimits(max_columns=4), "5 columns, more than the limit of 4"),
        (TableLimits(max_cells=9), "10 cells"),
        (TableLimits(max_bytes=50), "more than the limit of 50"),
    ],
)
def test_table_limits_are_checked_and_named(tmp_path, limits, message):
    p = _csv(tmp_path, HEAD + ROWS)
    with pytest.raises(hm.LogFormatError, match=message):
        logs.read_log(p, limits=limits)
    assert logs.read_log(p).n_samples == 2


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "10"])
def test_table_limits_are_validated(bad):
    with pytest.raises(hm.ParameterError, match="max_columns"):
        TableLimits(max_columns=bad)


# ---------------------------------------------------------------------- NPZ logs
def test_npz_round_trip_and_good_file(tmp_path):
    log = logs.read_log(_npz(tmp_path, columns=COLS, data=DATA))
    assert np.array_equal(log.theta, DATA[:, 2:])


@pytest.mark.parametrize(
    "arrays, message",
    [
        ({"columns": COLS, "data": DATA + 1j}, "complex"),
        ({"columns": COLS, "data": DATA.astype("datetime64[s]")}, "dates or durations"),
        ({"columns": np.array("time [s]"), "data": DATA}, "'columns' must be .*1-D"),
        ({"columns": COLS, "data": DATA, "meta": np.array("a: b")}, "'meta' must be"),
        ({"columns": COLS}, "needs arrays 'columns'"),
        ({"columns": COLS, "data": DATA.astype(object)}, "dtype object"),
    ],
)
def test_bad_npz_arrays_are_named(tmp_path, arrays, message):
    p = _npz(tmp_path, **arrays)
    with pytest.raises(hm.LogFormatError, match=message) as e:
        logs.read_log(p)
    assert str(p) in str(e.value)


def test_npy_named_npz_and_truncated_npz(tmp_path):
    npy = tmp_path / "log.npz"
    with open(npy, "wb") as fh:
        np.save(fh, DATA)
    with pytest.raises(hm.LogFormatError, match="not an NPZ archive"):
        logs.read_log(npy)
    whole = _npz(tmp_path, "whole.npz", columns=COLS, data=np.zeros((2000, 5)))
    cut = tmp_path / "cut.npz"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    with pytest.raises(hm.LogFormatError, match=str(cut)):
        logs.read_log(cut)


def test_npz_bomb_is_refused_from_the_zip_directory(tmp_path):
    """2 MB of zeros compress to a few kB: the decompressed size is read from the ZIP
    directory and refused before any array is inflated."""
    p = tmp_path / "bomb.npz"
    buf = io.BytesIO()
    data = np.zeros((50000, 5))
    data[:, 0] = np.arange(50000)  # time [s], increasing
    np.save(buf, data)
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("data.npy", buf.getvalue())
        b2 = io.BytesIO()
        np.save(b2, COLS)
        zf.writestr("columns.npy", b2.getvalue())
    assert p.stat().st_size < 400_000  # 2 MB of data
    with pytest.raises(hm.LogFormatError, match="decompresses to .* bytes, more than"):
        logs.read_log(p, limits=TableLimits(max_bytes=1_000_000))
    assert logs.read_log(p, limits=TableLimits(max_bytes=3_000_000)).n_samples == 50000


def test_npz_header_claiming_more_than_it_holds(tmp_path):
    p = tmp_path / "liar.npz"
    buf = io.BytesIO()
    np.save(buf, DATA)
    raw = buf.getvalue().replace(b"(2, 5)", b"(2000000000, 5)")
    with zipfile.ZipFile(p, "w") as zf:
        zf.writestr("data.npy", raw)
        b2 = io.BytesIO()
        np.save(b2, COLS)
        zf.writestr("columns.npy", b2.getvalue())
    with pytest.raises(hm.LogFormatError, match="truncated or corrupt"):
        logs.read_log(p)


# ---------------------------------------------------------------------- logs in memory
def test_nan_in_an_imu_reading_names_the_log_column_and_row():
    n = 5
    acc = np.tile([0.0, 0.0, 9.81], (n, 4, 1))
    gyr = np.zeros((n, 4, 3))
    gyr[3, 2, 1] = np.nan  # IMU 2 (phalanx 2), axis y, sample 3
    with pytest.raises(hm.LogFormatError) as e:
        logs.Log(time=np.arange(n) * 0.01, force=np.ones(n), imus=(0, 1, 2, 3), acc=acc, gyr=gyr)
    assert (e.value.column, e.value.row) == ("imu2_gyr_y", 4)


def test_nan_in_mahony_input_names_sample_and_axis():
    gyr = np.zeros((6, 2, 3))
    acc = np.tile([0.0, 0.0, 9.81], (6, 2, 1))
    acc[4, 1, 2] = np.nan
    with pytest.raises(hm.InputError, match=r"sample 4 \(row 5\), IMU 1 of 2 given, axis z"):
        MahonyFilter().run(gyr, acc, 0.01)


# ---------------------------------------------------------------------- model files
BASE = '[model]\nurdf = "softhand_finger.urdf"\n'


@pytest.mark.parametrize(
    "text, message",
    [
        ("[model]\nurdf = 5\n", r"\[model\] urdf must be a string"),
        (BASE + "package_dirs = 5\n", r"\[model\] package_dirs must be a list of strings"),
        (BASE + "package_dirs = [1]\n", r"\[model\] package_dirs must be a list of strings"),
        ("elastic = 5\n" + BASE, r"\[elastic\] must be a table"),
        (BASE + "[locked]\nj = []\n", r"\[locked\] j must be a number \[rad\]"),
        (BASE + "[locked]\nj = true\n", r"\[locked\] j must be a number"),
        (
            BASE + "[elastic]\nk=[1,2,3]\nP=[1,1,1]\nR=[1,1,1]\nbeta=[1,1,1]\nks=[40,80,120]\n",
            r"\[elastic\] ks .* must be a number \[1/rad\], got a list",
        ),
        (
            BASE + '[elastic]\nk=["230",2,3]\nP=[1,1,1]\nR=[1,1,1]\nbeta=[1,1,1]\n',
            r"\[elastic\] k must be .*'230' is not a number",
        ),
        (BASE + "[motor]\nalpha = true\n", r"\[motor\] alpha must be a number \[N/A\]"),
        (BASE + '[motor]\nalpha = "20"\n', r"\[motor\] alpha must be a number"),
        (BASE + '[motor]\nalpha = 20\noffset = "x"\n', r"\[motor\] offset must be a number"),
        (BASE + "[motor]\nalpha = 20\nalfa = 2\n", r"unknown key\(s\) alfa in \[motor\]"),
        (BASE + "[transmission]\nr = [0.01]\nrho = 1\n", r"alfa|rho in \[transmission\]"),
        (BASE + "name = 5\n", r"\[model\] name must be a string"),
        (BASE + "phalanges = 5\n", r"\[model\] phalanges must be a list of strings"),
        (BASE + '[coupling]\nj = ["m", "x"]\n', r"\[coupling\] j must be \[master"),
        (BASE + "gravity = [0, 0, true]\n", r"\[model\] gravity must be .*True"),
        (BASE + "name = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
    ],
)
def test_bad_model_file_values_name_key_and_type(tmp_path, text, message):
    p = _csv(tmp_path, text, "m.toml")
    with pytest.raises(hm.ModelFileError, match=message) as e:
        modelfile.load(p)
    assert "could not convert" not in str(e.value)


def test_package_dirs_string_is_one_folder(tmp_path):
    p = _csv(tmp_path, BASE + 'package_dirs = "meshes"\n', "m.toml")
    assert modelfile.load(p).package_dirs == (str((tmp_path / "meshes").resolve()),)


def test_non_utf8_model_file_names_the_byte_and_line(tmp_path):
    p = _csv(tmp_path, b'[model]\nurdf = "caf\xe9.urdf"\n', "m.toml")
    with pytest.raises(hm.ModelFileError, match=r"not UTF-8 text \(byte 0xe9 on line 2\)"):
        modelfile.load(p)


def test_bad_params_file_tables(tmp_path):
    el = "[elastic]\nk=[1,2,3]\nP=[1,1,1]\nR=[1,1,1]\nbeta=[1,1,1]\n"
    p = _csv(tmp_path, "calibration = 5\n" + el, "p.toml")
    with pytest.raises(hm.ModelFileError, match=r"\[calibration\] must be a table"):
        modelfile.load_params(p)
    p = _csv(tmp_path, el + "[extra]\na = 1\n", "q.toml")
    with pytest.raises(hm.ModelFileError, match="unknown table.*extra"):
        modelfile.load_params(p)


# ---------------------------------------------------------------------- the estimator
@pytest.fixture(scope="module")
def estimators(softhand_finger):
    out = {}
    for m in ("paper", "nnls", "pinv", "friction_cone", "located"):
        opts = {"friction": 0.5} if m == "friction_cone" else {}
        out[m] = hm.ContactEstimator(
            softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, method=m, **opts
        )
    return out


Q0 = np.radians([31.94, 41.87, 59.33]) / 2
METHODS = ("paper", "nnls", "pinv", "friction_cone", "located")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "g, message",
    [
        (9.81, r"g must have shape \(3,\)"),
        ("down", "g must be numeric"),
        ([[0, 0], [0, 0, -9.81]], "g must be a numeric array of regular shape"),
        (np.zeros((1, 1, 3)), r"g must have shape \(3,\)"),
        ([0, 0, -9.81 + 1j], "g holds complex values"),
    ],
)
def test_bad_gravity_is_an_input_error(estimators, method, g, message):
    with pytest.raises(hm.InputError, match=message) as e:
        estimators[method].estimate(Q0, 8.0, g)
    assert e.value.argument == "g"


@pytest.mark.parametrize("method", METHODS)
def test_complex_and_date_inputs_are_refused(estimators, method):
    est = estimators[method]
    with pytest.raises(hm.InputError, match="q holds complex values"):
        est.estimate(Q0 + 0j, 8.0)
    with pytest.raises(hm.InputError, match="f holds complex values"):
        est.estimate(Q0, 8.0 + 1j)
    with pytest.raises(hm.InputError, match="dates or durations"):
        est.estimate(Q0, np.datetime64("2024-01-01"))


@pytest.mark.parametrize("method", METHODS)
def test_empty_batch_gives_empty_results_of_the_right_shapes(estimators, method):
    est = estimators[method]
    one = est.estimate(Q0[None], [8.0], (0, 0, -9.81))
    res = est.estimate(np.zeros((0, 3)), np.zeros(0), (0, 0, -9.81))
    assert res.forces.shape == (0, 3) and res.valid.shape == (0,)
    assert res.points.shape == (0, 3, 3) and res.clipped.shape == (0, 3)
    assert type(res.details) is type(one.details)


@pytest.mark.parametrize("method", METHODS)
def test_overflowing_samples_are_flagged_and_the_rest_solved(estimators, method):
    """q = 1e308 (finite) and f = 1e300 overflow: those samples are invalid, the others
    equal their one-sample estimates."""
    est = estimators[method]
    q = np.vstack([Q0, np.full(3, 1e308), Q0 * 0.9, Q0])
    f = np.array([8.0, 8.0, 7.0, 1e300])
    res = est.estimate(q, f, (0, 0, -9.81))
    assert res.valid.tolist()[:3] == [True, False, True] and not res.valid[3]
    assert np.all(np.isnan(res.forces[1]))
    assert not np.any(res.valid & ~np.isfinite(res.residual_norm))
    for s in (0, 2):
        single = est.estimate(q[s], f[s], (0, 0, -9.81))
        np.testing.assert_allclose(res.forces[s], single.forces, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("clip_tol", [-1.0, np.nan, np.inf])
def test_bad_clip_tol_is_a_parameter_error(softhand_finger, clip_tol):
    with pytest.raises(hm.ParameterError, match="clip_tol"):
        hm.ContactEstimator(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, clip_tol=clip_tol)


# ---------------------------------------------------------------------- the CLI
def test_cli_bad_argument_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["estimate", "--model", "m.toml"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1
    assert err.startswith("handmodel estimate: error:") and "--out" in err


def _gripper_log(tmp_path, current, theta1=None):
    n = 6
    theta = np.tile([0.6, 0.8, 1.0], (n, 1))
    if theta1 is not None:  # every joint of sample 2
        theta[2, :] = theta1
    cur = np.full(n, 0.3)
    cur[2] = current
    return logs.write_log(
        tmp_path / "log.csv", logs.Log(time=np.arange(n) * 0.01, current=cur, theta=theta)
    )


@pytest.mark.parametrize(
    "current, theta1, nan_forces",
    [(1e300, None, False), (0.3, 1e308, True), (0.3, 1e200, False)],
)
def test_estimate_flags_an_overflowing_row_and_view_reads_the_file(
    tmp_path, current, theta1, nan_forces
):
    from handmodel.cli._target import load_target
    from handmodel.cli.view import trajectory

    src = _gripper_log(tmp_path, current, theta1)
    target = load_target(str(MODEL))
    for name in ("forces.csv", "forces.npz"):
        dst = tmp_path / name
        rc = cli.main(["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(dst)])
        assert rc == 0
        table = logs.read_table(dst, finite=False)
        assert table.column("valid").tolist() == [1, 1, 0, 1, 1, 1]
        assert np.isnan(table.column("lambda1")[2]) == nan_forces
        if nan_forces:  # the strict reader refuses what the lenient one keeps
            with pytest.raises(hm.LogFormatError, match="not a finite number"):
                logs.read_table(dst)
        t, q, forces = trajectory(target, str(dst))
        assert np.all(np.isfinite(q)) and len(t) == 6
        assert np.all(np.isfinite(forces)) and np.all(forces[2] == 0)
        out = tmp_path / f"{name}.html"
        argv = ["view", "--model", str(MODEL), "--log", str(dst), "--no-serve", "--out"]
        assert cli.main([*argv, str(out)]) == 0
        assert out.stat().st_size > 0


def _under_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    return str(tmp_path / "f" / "out.csv")


@pytest.mark.parametrize(
    "target, message",
    [
        (lambda d: str(d), "is a directory"),
        (_under_a_file, "is a file, not a folder"),
        (lambda d: "/proc/forces.csv", "cannot write /proc/forces.csv"),
    ],
)
def test_cli_bad_out_is_refused_before_work(tmp_path, capsys, target, message):
    src = _gripper_log(tmp_path, 0.3)
    out = target(tmp_path)
    for argv in (
        ["estimate", "--model", str(MODEL), "--log", str(src), "--out", out],
        ["calibrate", "--model", str(MODEL), "--log", str(src), "--out", out],
        ["view", "--model", str(URDF), "--no-serve", "--out", out],
    ):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and "Traceback" not in err


@pytest.mark.parametrize(
    "plot, message", [("fig.xyz", r"\.xyz is not an image format"), ("d.png", "is a directory")]
)
def test_calibrate_bad_plot_is_refused_before_the_params_file(tmp_path, capsys, plot, message):
    (tmp_path / "d.png").mkdir()
    src = _gripper_log(tmp_path, 0.3)
    params = tmp_path / "params.toml"
    argv = ["calibrate", "--model", str(MODEL), "--log", str(src), "--out", str(params)]
    assert cli.main([*argv, "--plot", str(tmp_path / plot)]) == 2
    assert message.replace("\\", "") in capsys.readouterr().err.replace("\\", "")
    assert not params.exists()


@pytest.mark.parametrize("hold", ["inf", "nan", "-1"])
def test_view_hold_must_be_finite(capsys, hold):
    assert cli.main(["view", "--model", str(URDF), "--no-serve", "--hold", hold]) == 2
    assert "--hold must be a finite number of seconds" in capsys.readouterr().err


def test_reproduce_out_under_a_file(tmp_path, capsys):
    assert cli.main(["reproduce", "fig3", "--out", _under_a_file(tmp_path)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_a_non_finite_posture_is_named_by_sample_and_column(softhand_finger):
    est = hm.ContactEstimator(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r)
    with pytest.raises(hm.InputError, match="at sample 0, column 1"):
        est.estimate([0.1, np.nan, 0.2], 8.0)
    with pytest.raises(hm.InputError, match="at sample 2, column 0"):
        est.estimate([[0.1, 0.2, 0.2]] * 2 + [[np.inf, 0.2, 0.2]], 8.0)
