"""``handmodel estimate`` on hands whose fingers share a coordinate (one motor across
fingers): the log gives the hand's coordinates, the hand is solved as one balance.

The torques of the synthetic logs come from the tests' own URDF reading
(``tests/_urdf_reference.py``: central differences of its contact points and potential
energy, :func:`test_shared._differences`), not from the estimator; the force ranges of an
underdetermined one-coordinate hand are checked against their closed form (one equation
``a . lambda = tau`` with ``lambda >= 0``: each force in ``[0, tau / a_k]``).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from _urdf_reference import Reference
from test_shared import ROBOTIQ, THIRD, _differences, _pinocchio, _robotiq

import handmodel as hm
from handmodel import cli
from handmodel.exceptions import LimitsWarning
from handmodel.sensing.logs import read_table, write_table

DATA = Path(__file__).parent / "data"
GRIPPER = DATA / "one_motor_gripper.urdf"
MODEL = DATA / "one_motor_gripper.toml"
G = np.array([0.4, -2.0, -9.81])  # [m/s^2], the model file's gravity
R, K = 0.01, 0.02  # the model file's moment arm [m] and spring [N m/rad]


def _log(path: Path, q, f, *, current=False, columns=("motor_joint",)) -> Path:
    q = np.atleast_2d(np.asarray(q, float).T).T
    effort = ("current [A]", np.asarray(f) / 10.0) if current else ("force [N]", f)
    head = ["time [s]", effort[0], *(f"{c} [rad]" for c in columns)]
    data = np.column_stack([0.01 * np.arange(len(q)), effort[1], q])
    write_table(path, head, data)
    return path


def _grasp_log(tmp_path, qs, F):
    """Motor forces [N] holding grasp forces ``F`` on both distal pads, the object's
    weight negligible: ``r f = J^T lambda + G + k q``."""
    ref = Reference(GRIPPER)
    lam = np.array([0.0, F, 0.0, F])
    f = []
    for q in qs:
        A, g = _differences(hm.Hand.from_urdf(GRIPPER), ref, [q])
        f.append((A[0] @ lam + g[0] + K * q) / R)
    return _log(tmp_path / "log.csv", qs, np.array(f)), lam


def _run(*argv) -> int:
    return cli.main(["estimate", *map(str, argv)])


def _lambdas(table, m=4, suffix=""):
    return np.column_stack([table.column(f"lambda{j + 1}{suffix}") for j in range(m)])


def test_grasp_hypothesis_recovers_the_forces_from_the_cli(tmp_path):
    qs = [0.25, 0.5, 0.7]
    log, lam = _grasp_log(tmp_path, qs, 2.0)
    out = tmp_path / "forces.csv"
    assert _run("--model", MODEL, "--log", log, "--out", out, "--grasp") == 0
    t = read_table(out, finite=False)
    np.testing.assert_allclose(_lambdas(t), np.tile(lam, (3, 1)), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(_lambdas(t, suffix="_min"), _lambdas(t, suffix="_max"))
    assert np.all(t.column("valid") == 1) and not np.any(t.column("underdetermined"))
    np.testing.assert_allclose(t.column("motor_joint"), qs)
    assert t.meta["method"] == "shared+grasp"
    assert t.meta["columns"].split()[1] == "2:left/left_distal"
    # the same pads, named
    named = tmp_path / "named.csv"
    pads = ["--pads", "left=left_distal", "right=right_distal"]
    assert _run("--model", MODEL, "--log", log, "--out", named, *pads) == 0
    np.testing.assert_array_equal(_lambdas(read_table(named, finite=False)), _lambdas(t))


def test_without_a_hypothesis_the_ranges_are_written_not_a_pick(tmp_path):
    qs = np.array([0.2, 0.6])
    log, _ = _grasp_log(tmp_path, qs, 1.5)
    f = read_table(log).column("force")
    out = tmp_path / "forces.csv"
    assert _run("--model", MODEL, "--log", log, "--out", out) == 0
    t = read_table(out, finite=False)
    assert np.all(np.isnan(_lambdas(t)))  # never one solution picked
    assert np.all(t.column("underdetermined") == 1) and not np.any(t.column("valid"))
    hand = hm.Hand.from_urdf(GRIPPER)
    for s, q in enumerate(qs):
        a, g = _pinocchio(hand, [q], G)
        tau = R * f[s] - K * q - g[0]
        np.testing.assert_allclose(t.column(f"lambda{1}_min")[s], 0.0, atol=1e-12)
        np.testing.assert_allclose(_lambdas(t, suffix="_max")[s], tau / a[0], rtol=1e-9)
    assert t.meta["method"] == "shared"


def test_a_urdf_with_options_gives_the_model_files_forces(tmp_path):
    log, _ = _grasp_log(tmp_path, [0.3, 0.55], 1.0)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _run("--model", MODEL, "--log", log, "--out", a, "--grasp") == 0
    opts = ["--r", R, "--stiffness", K, "--rest", 0.0, "--gravity", *G]
    assert _run("--model", GRIPPER, "--log", log, "--out", b, "--grasp", *opts) == 0
    np.testing.assert_array_equal(
        _lambdas(read_table(a, finite=False)), _lambdas(read_table(b, finite=False))
    )
    # a current log through the motor constant gives the same forces
    cur = _log(tmp_path / "cur.csv", [0.3, 0.55], read_table(log).column("force"), current=True)
    c = tmp_path / "c.csv"
    assert _run("--model", MODEL, "--log", cur, "--out", c, "--grasp") == 0
    np.testing.assert_allclose(
        _lambdas(read_table(c, finite=False)), _lambdas(read_table(a, finite=False)), rtol=1e-12
    )


def test_bad_input_is_named(tmp_path, capsys):
    out = tmp_path / "forces.csv"
    theta = tmp_path / "theta.csv"
    write_table(
        theta,
        ["time [s]", "force [N]", "theta1 [rad]", "theta2 [rad]"],
        [[0.0, 1.0, 0.2, 0.1]],
    )
    cases = [
        (["--log", theta], "missing coordinate column(s) 'motor_joint [rad]'"),
        (["--log", theta], "per-phalanx columns theta1"),
        (["--log", _log(tmp_path / "x.csv", [0.3], [1.0], columns=("q1",))], "motor_joint"),
        (["--log", theta, "--method", "nnls"], "--method and --friction do not apply"),
        (["--log", theta, "--pads", "left=left_distal", "right"], "every entry as FINGER=LINK"),
        (["--log", theta, "--pads", "thumb"], "thumb"),
        (["--log", theta, "--r", "0.01"], "--r: for a URDF"),
    ]
    for extra, message in cases:
        assert _run("--model", MODEL, "--out", out, *extra) != 0
        assert message in capsys.readouterr().err, extra
    assert _run("--model", GRIPPER, "--log", theta, "--out", out) != 0
    assert "give --r R" in capsys.readouterr().err
    cur = _log(tmp_path / "cur.csv", [0.3], [1.0], current=True)
    assert _run("--model", GRIPPER, "--log", cur, "--out", out, "--r", "0.01") != 0
    assert "--alpha" in capsys.readouterr().err
    # hypothesis options on a hand whose fingers share nothing
    from handmodel._data import bundled

    finger = bundled("softhand_finger.toml")
    assert _run("--model", finger, "--log", theta, "--out", out, "--grasp") != 0
    assert "--grasp: only for a hand whose fingers share a coordinate" in capsys.readouterr().err
    urdf = bundled("softhand_finger.urdf")  # a finger's URDF with --r: give a model file
    assert _run("--model", urdf, "--log", theta, "--out", out, "--r", "0.008") != 0
    err = capsys.readouterr().err
    assert "--r: only for a hand whose fingers share" in err and "give a model file" in err
    assert not out.exists()


# ---------------------------------------------------------------------- Robotiq files
robotiq_files = pytest.mark.parametrize(
    "path",
    [pytest.param(p, id=p.parent.name) for p in ROBOTIQ]
    or [pytest.param(None, marks=pytest.mark.skip(reason=f"needs {THIRD} (absent)"))],
)


@robotiq_files
def test_robotiq_model_file_estimates_with_ranges(path, tmp_path):
    model = tmp_path / "robotiq.toml"
    model.write_text(
        f'[model]\nurdf = "{path}"\npackage_dirs = ["{path.parent}"]\n'
        f"gravity = {G.tolist()}\n[hand]\n[transmission]\nr = [1.0]\n"
    )
    qs, f = np.array([0.2, 0.5]), np.array([0.8, 1.5])  # motor torque [N m]
    log = _log(tmp_path / "log.csv", qs, f, columns=("finger_joint",))
    out = tmp_path / "forces.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)
        assert _run("--model", model, "--log", log, "--out", out) == 0
        hand = _robotiq(path)
    t = read_table(out, finite=False)
    m = sum(fg.m for fg in hand.fingers.values())
    assert np.all(t.column("underdetermined") == 1) and np.all(np.isnan(_lambdas(t, m)))
    for s, q in enumerate(qs):
        a, g = _pinocchio(hand, [q], G)
        tau = f[s] - g[0]
        hi = _lambdas(t, m, "_max")[s]
        pos = a[0] > 1e-9 * np.abs(a[0]).max()
        np.testing.assert_allclose(hi[pos], tau / a[0][pos], rtol=1e-7)
        np.testing.assert_allclose(_lambdas(t, m, "_min")[s], 0.0, atol=1e-9)


@robotiq_files
def test_robotiq_grasp_through_the_model_files_pads(path, tmp_path):
    """The pads as [contacts.<link>] of the model file, --pads naming them: the grasp
    forces of torques from the independent URDF reading come back."""
    from test_shared import _pads

    ref = Reference(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)
        pads = _pads(_robotiq(path), ref)
        hand = _robotiq(path, contacts=pads)
    assert len(pads) == 2, pads
    contacts = ""
    for links in pads.values():
        for link, (point, direction) in links.items():
            contacts += (
                f"[contacts.{link}]\npoint = {list(map(float, point))}\n"
                f"direction = {list(map(float, direction))}\n"
            )
    model = tmp_path / "robotiq.toml"
    model.write_text(
        f'[model]\nurdf = "{path}"\npackage_dirs = ["{path.parent}"]\n'
        f"gravity = {G.tolist()}\n[hand]\n[transmission]\nr = [1.0]\n{contacts}"
    )
    columns = [(k, p) for k, f in hand.fingers.items() for p in f.phalanges]
    held = [columns.index((k, next(iter(v)))) for k, v in pads.items()]
    qs, F = np.array([0.2, 0.55]), 4.0
    lam = np.zeros(len(columns))
    lam[held] = F
    f = []
    for q in qs:
        A, g = _differences(hand, ref, [q])
        f.append(A[0] @ lam + g[0])
    log = _log(tmp_path / "log.csv", qs, np.array(f), columns=("finger_joint",))
    out = tmp_path / "forces.csv"
    named = [f"{k}={next(iter(v))}" for k, v in pads.items()]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)
        assert _run("--model", model, "--log", log, "--out", out, "--pads", *named) == 0
    t = read_table(out, finite=False)
    assert np.all(t.column("valid") == 1)
    np.testing.assert_allclose(_lambdas(t, len(columns)), np.tile(lam, (2, 1)), atol=1e-6)
