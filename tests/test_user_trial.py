"""Defects a first use of the installed package ran into: bad inputs and consistency.

Each test states what was wrong: validity that ignored the residual, negative tendon
forces accepted, a silent first compilation, the prior missing from a forces file, the
Robotiq linkage bars loaded as fingers, undetermined forces reported as numbers, the
resultant's ranges, option names in Python syntax on the command line, and an unknown
method's exception type.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

import handmodel as hm
from handmodel import cli, modelfile
from handmodel.designs import softhand
from handmodel.estimation import stops
from handmodel.exceptions import InputError, LimitsWarning, LogFormatError, ParameterError
from handmodel.sensing import logs

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "urdf" / "softhand_finger.toml"
GRIPPER = ROOT / "tests" / "data" / "one_motor_gripper.urdf"
GRIPPER_MODEL = ROOT / "tests" / "data" / "one_motor_gripper.toml"
THIRD = ROOT.parent / "shared" / "hands" / "third_party"


def _finger_estimator(**kw):
    finger = hm.Finger.from_urdf(softhand.BUNDLED_URDF)
    p = softhand.DEFAULTS
    return hm.ContactEstimator(finger, p.ligament(), p.r, kernel="numpy", **kw)


def _needs(folder: Path):
    return pytest.mark.skipif(not folder.is_dir(), reason=f"{folder} is absent")


# ---------------------------------------------------------------------- 1: consistent
def test_a_clipped_paper_estimate_is_valid_but_not_consistent():
    """Torques that ask for a negative proximal force: ``paper`` clips it, the sample
    stays ``valid`` (the method solved it) but its forces leave more of ``tau``
    unexplained than ``tau`` itself; ``consistent`` says so."""
    est = _finger_estimator()
    q = np.radians([[31.94, 41.87, 59.33], [20.0, 30.0, 40.0]]) / 2
    problem = est.build(q, 8.0)
    lam = np.array([[-1.0, 0.1, 0.05], [0.5, 0.0, 0.3]])  # [N]: sample 0 impossible
    tau = np.einsum("nij,nj->ni", problem.A, lam)
    res = est.solve(dataclasses.replace(problem, tau=tau))
    # independent: the square solve, clipped, and what it leaves
    raw = np.linalg.solve(problem.A, tau[..., None])[..., 0]
    left = np.einsum("nij,nj->ni", problem.A, np.maximum(raw, 0)) - tau
    np.testing.assert_allclose(res.residual, left, atol=1e-12)
    assert res.clipped[0].any() and not res.clipped[1].any()
    assert res.valid.tolist() == [True, True]  # valid: solved as the method states it
    assert np.linalg.norm(left[0]) > np.linalg.norm(tau[0])  # more than the torque
    assert res.consistent.tolist() == [False, True]
    # the stated tolerance: 10 % of |tau|
    ratio = np.linalg.norm(left, axis=1) / np.linalg.norm(tau, axis=1)
    assert res.consistent.tolist() == (ratio <= 0.1).tolist()


def test_forces_file_has_consistent_next_to_valid(tmp_path):
    src = logs.write_log(
        tmp_path / "log.csv",
        logs.Log(
            time=np.arange(3) * 0.01, force=np.full(3, 6.0), theta=np.tile([0.6, 0.8, 1.0], (3, 1))
        ),
    )
    out = tmp_path / "forces.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(out)]
    assert cli.main([*argv, "--method", "paper"]) == 0
    table = logs.read_table(out, finite=False)
    names = list(table.names)
    assert names[names.index("valid") + 1] == "consistent"
    est = modelfile.load(MODEL).estimator("paper", kernel="numpy")
    q = est.finger.from_relative_angles(np.tile([0.6, 0.8, 1.0], (3, 1)))
    g = modelfile.load(MODEL).gravity
    expect = est.estimate(q, 6.0, g).consistent
    assert table.column("consistent").tolist() == expect.astype(float).tolist()


# ---------------------------------------------------------------------- 2: tendon force
@pytest.mark.parametrize(
    "f, where",
    [(-1.0, "the sample"), ([2.0, -0.5, 1.0], "sample 1"), ([1.0, -1e300], "sample 1")],
)
def test_a_negative_tendon_force_is_refused_naming_the_sample(f, where):
    est = _finger_estimator()
    q = np.full((np.size(f), 3), 0.3)
    with pytest.raises(InputError, match=f"f is negative .* at {where}: a tendon pulls"):
        est.estimate(q if np.ndim(f) else q[0], f)
    with pytest.raises(InputError, match="a tendon pulls"):
        hm.StreamingEstimator(est).update(q[0], -1.0)


def test_nan_and_inf_tendon_forces_are_refused_and_zero_is_allowed():
    est = _finger_estimator()
    for bad in (np.nan, np.inf):
        with pytest.raises(InputError, match="non-finite"):
            est.estimate(np.full((2, 3), 0.3), [1.0, bad])
    res = est.estimate(np.full(3, 0.3), 0.0)  # a slack tendon: the springs' balance
    assert np.all(np.isfinite(res.forces))


def test_hand_estimators_refuse_a_negative_tendon_force():
    grip = hm.Hand.from_urdf(GRIPPER)
    shared = hm.SharedHandEstimator(grip, transmission=[1.0])
    with pytest.raises(InputError, match="sample 1: a tendon pulls"):
        shared.estimate([[0.3], [0.4]], [0.1, -0.1])


@pytest.mark.parametrize(
    "column, values, row", [("force", [6.0, -2.0, 6.0], 2), ("current", [0.3, 0.3, -1e300], 3)]
)
def test_cli_refuses_a_negative_tendon_force_naming_column_and_row(
    tmp_path, capsys, column, values, row
):
    log = logs.Log(
        time=np.arange(3) * 0.01,
        theta=np.tile([0.6, 0.8, 1.0], (3, 1)),
        **{column: np.array(values)},
    )
    src = logs.write_log(tmp_path / "log.csv", log)
    out = tmp_path / "forces.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(out)]
    for extra in ([], ["--chunk-size", "2"]):
        assert cli.main([*argv, "--method", "paper", *extra]) == 2
        err = capsys.readouterr().err
        assert f"column '{column}', row {row}: negative {column}" in err, err
        assert "a tendon pulls" in err and not out.exists()
    with pytest.raises(LogFormatError, match=f"row {row}") as e:
        logs.read_log(src).tendon_force(hm.Motor(10.0))
    assert e.value.column == column and e.value.row == row


# ---------------------------------------------------------------------- 3: compiling
_COMPILE = """
import warnings
warnings.simplefilter("always")
from handmodel import _compile_notice
_compile_notice.install(import_numba=True)
from handmodel.estimation._special_nb import ndtr
ndtr(0.25)
ndtr(0.5)
"""


def test_first_compilation_is_told_once_and_a_cached_run_is_silent(tmp_path):
    pytest.importorskip("numba")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        r = subprocess.run(
            [sys.executable, "-c", _COMPILE], env=env, capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, r.stderr
        return r.stderr

    first, second = run(), run()
    assert first.count("CompileNotice: compiling handmodel's numba kernels (first run only") == 1
    assert "CompileNotice" not in second  # loaded from the cache: nothing compiled


def test_estimators_that_run_compiled_kernels_install_the_notice():
    pytest.importorskip("numba")
    from handmodel import _compile_notice

    finger = hm.Finger.from_urdf(softhand.BUNDLED_URDF)
    hm.ContactEstimator(finger, softhand.DEFAULTS.ligament(), softhand.DEFAULTS.r, "auto")
    assert _compile_notice.installed()


# ---------------------------------------------------------------------- 4: the prior
def test_auto_forces_file_names_its_prior_and_options(tmp_path):
    theta = np.tile([0.6, 0.8, 1.0], (2, 1))
    src = logs.write_log(
        tmp_path / "log.csv",
        logs.Log(time=np.arange(2) * 0.01, force=np.full(2, 6.0), theta=theta),
    )
    out = tmp_path / "forces.csv"
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(out)]
    assert cli.main([*argv, "--method", "auto"]) == 0
    meta = logs.read_table(out, finite=False).meta
    assert meta["method"] == "auto"
    assert "shipped prior 'softhand', chosen by the finger's phalanx lengths" in meta["prior"]
    assert "level=0.9" in meta["method_options"] and "draws=200" in meta["method_options"]


def test_the_uninformative_prior_is_named(tmp_path):
    from handmodel.designs.planar import planar_finger_urdf
    from handmodel.estimation.methods.auto import chosen_prior

    # 60 and 30 mm: no shipped prior has these lengths (the gripper's 50/40 mm fingers
    # are the OpenHand prior's)
    path = tmp_path / "finger.urdf"
    path.write_text(
        planar_finger_urdf((0.060, 0.030), width=0.02, thickness=0.015, density=1200.0)
    )
    finger = hm.Finger.from_urdf(path)
    prior, said = chosen_prior(finger)
    assert prior is None and said.startswith("ContactPrior.uninformative(2)")
    gripper = hm.Hand.from_urdf(GRIPPER).fingers["left"]
    prior, said = chosen_prior(gripper)
    assert prior is not None and "'openhand'" in said


# ---------------------------------------------------------------------- 5: linkage bars
_BARS = """
  <link name="left_bar">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.01"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/>
      <geometry><box size="0.01 0.01 0.04"/></geometry></collision>
  </link>
  <link name="right_bar">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.01"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/>
      <geometry><box size="0.01 0.01 0.04"/></geometry></collision>
  </link>
  <joint name="left_bar_joint" type="revolute">
    <origin xyz="0 -0.02 0.02"/><parent link="palm"/><child link="left_bar"/>
    <axis xyz="-1 0 0"/><limit lower="0" upper="0.9" effort="10" velocity="2"/>
    <mimic joint="motor_joint" multiplier="1" offset="0"/>
  </joint>
  <joint name="right_bar_joint" type="revolute">
    <origin xyz="0 0.02 0.02"/><parent link="palm"/><child link="right_bar"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.9" effort="10" velocity="2"/>
    <mimic joint="right_proximal_joint" multiplier="1" offset="0"/>
  </joint>
</robot>"""


def _with_bars() -> str:
    return GRIPPER.read_text().replace("</robot>", _BARS)


def test_linkage_bars_are_not_fingers_on_a_synthetic_four_bar():
    """The gripper with a parallel bar beside each finger (a one-link chain from the
    palm on the finger's first coupling line, nothing below it): two fingers named from
    their links, the bars reported, and the grasp pads on the fingers' distal links."""
    hand = hm.Hand.from_description(hm.description.load(_with_bars(), from_string=True))
    assert list(hand.fingers) == ["left", "right"]
    assert hand.linkages == {"left_bar": "left_bar_joint", "right_bar": "right_bar_joint"}
    est = hm.SharedHandEstimator(hand, transmission=[1.0])
    cols = hm.GraspHypothesis().columns(hand)
    assert [est.columns[j] for j in cols] == [("left", "left_distal"), ("right", "right_distal")]
    # the bars still follow the motor (drawn, and their weight acts on it)
    full = hand.full_configuration([0.4])
    names = hand.coupling.joint_names
    assert full[names.index("left_bar_joint")] == pytest.approx(0.4)
    plain = hm.Hand.from_urdf(GRIPPER)
    g = (0.0, 0.0, -9.81)
    heavier = est.build([0.4], 0.0, g).gravity
    lighter = hm.SharedHandEstimator(plain, transmission=[1.0]).build([0.4], 0.0, g).gravity
    assert not np.allclose(heavier, lighter)


def test_a_one_link_jaw_mirrored_by_mimic_stays_a_finger():
    """Two one-link jaws, the second a <mimic> of the first against it: no chain goes
    on beyond the other's line, so both are fingers."""
    text = """<robot name="jaws">
  <link name="palm">
    <collision><geometry><box size="0.02 0.08 0.02"/></geometry></collision></link>
  <link name="left_jaw"><inertial><origin xyz="0 0 0.02"/><mass value="0.01"/>
    <inertia ixx="1e-6" iyy="1e-6" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/>
      <geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
  <link name="right_jaw"><inertial><origin xyz="0 0 0.02"/><mass value="0.01"/>
    <inertia ixx="1e-6" iyy="1e-6" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02"/>
      <geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
  <joint name="left_jaw_joint" type="revolute"><origin xyz="0 -0.03 0.02"/>
    <parent link="palm"/><child link="left_jaw"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.9" effort="10" velocity="2"/></joint>
  <joint name="right_jaw_joint" type="revolute"><origin xyz="0 0.03 0.02"/>
    <parent link="palm"/><child link="right_jaw"/><axis xyz="-1 0 0"/>
    <limit lower="-0.9" upper="0" effort="10" velocity="2"/>
    <mimic joint="left_jaw_joint" multiplier="-1" offset="0"/></joint>
</robot>"""
    hand = hm.Hand.from_description(hm.description.load(text, from_string=True))
    assert list(hand.fingers) == ["left", "right"] and hand.linkages == {}


@pytest.mark.parametrize(
    "name", ["robotiq_2f85/robotiq_arg2f_85.urdf", "robotiq_2f140/robotiq_arg2f_140.urdf"]
)
@_needs(THIRD)
def test_robotiq_inner_knuckles_are_linkage_bars(name, capsys):
    path = THIRD / name
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LimitsWarning)
        hand = hm.Hand.from_urdf(path, package_dirs=[path.parent])
        assert cli.main(["info", str(path), "--package-dir", str(path.parent)]) == 0
    assert "linkage bar left_inner_knuckle (left_inner_knuckle_joint)" in capsys.readouterr().out
    assert list(hand.fingers) == ["left", "right"]
    assert set(hand.linkages) == {"left_inner_knuckle", "right_inner_knuckle"}
    cols = hm.GraspHypothesis().columns(hand)
    est = hm.SharedHandEstimator(hand, transmission=[1.0])
    pads = [est.columns[j] for j in cols]
    assert pads == [("left", "left_inner_finger"), ("right", "right_inner_finger")]


# ---------------------------------------------------------------------- 6: shared NaN
def test_shared_estimate_is_nan_where_undetermined_as_the_forces_file(tmp_path):
    grip = hm.Hand.from_urdf(GRIPPER)
    est = hm.SharedHandEstimator(grip, transmission=[1.0])
    res = est.estimate([[0.3], [0.5]], [0.1, 0.2])
    assert not res.determined.any()
    assert np.all(np.isnan(res.forces))
    one = res.details.nnls_forces
    assert np.all(one >= 0)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", est.build([[0.3], [0.5]], [0.1, 0.2]).A, one), res.tau, atol=1e-12
    )
    assert np.all(
        (res.force_range[..., 0] <= one + 1e-12) & (one <= res.force_range[..., 1] + 1e-12)
    )
    held = est.estimate([[0.3]], [0.1], hypothesis=hm.GraspHypothesis())
    assert held.determined.all() and np.all(np.isfinite(held.forces))
    np.testing.assert_array_equal(held.forces, held.details.nnls_forces)


# ---------------------------------------------------------------------- 7: resultant
def _lp_range(b: np.ndarray, t: float) -> np.ndarray:
    """Least and greatest of each force over ``b . lambda = t``, ``lambda >= 0``."""
    out = []
    for j in range(len(b)):
        c = np.zeros(len(b))
        c[j] = 1.0
        lo = linprog(c, A_eq=b[None], b_eq=[t], bounds=(0, None), method="highs")
        hi = linprog(-c, A_eq=b[None], b_eq=[t], bounds=(0, None), method="highs")
        out.append([lo.x[j], hi.x[j]])
    return np.array(out)


def test_closed_form_ranges_of_one_torque_equal_the_linear_programmes():
    rng = np.random.default_rng(3)
    A = rng.uniform(0.01, 0.1, (5, 1, 3))
    tau = rng.uniform(0.0, 0.5, (5, 1))
    tau[0] = 0.0
    st = stops.solve_at_stops(A, tau, np.zeros((5, 1), np.int8))
    for s in range(5):
        ref = _lp_range(A[s, 0], tau[s, 0])
        np.testing.assert_allclose(st.lower[s], ref[:, 0], atol=1e-9)
        np.testing.assert_allclose(st.upper[s], ref[:, 1], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(A[s, 0] @ st.forces[s], tau[s, 0], atol=1e-14)
    assert st.determined[0].all() and not st.determined[1:].any()


def test_resultant_ranges_on_a_coupled_finger_are_what_the_torque_leaves():
    """One coordinate, two phalanges: every method's ``force_range`` is the torque's
    bound on each phalanx, ``[0, tau / b_j]``, and no force is determined (before, the
    ranges were the resultant's own forces, marked determined)."""
    grip = hm.Hand.from_urdf(GRIPPER)
    finger = grip.fingers["left"]
    assert finger.n == 1 and finger.m == 2
    for method in ("resultant", "paper", "nnls"):
        est = hm.ContactEstimator(finger, transmission=[0.01], method=method, kernel="numpy")
        q = np.array([[0.3], [0.6]])
        res = est.estimate(q, 20.0)
        assert res.underdetermined.all() and not res.valid.any()
        assert not res.determined.any()
        for s in range(2):
            b = finger.reduced_jacobian(q[s])[0]
            assert np.all(b > 0)
            np.testing.assert_allclose(res.force_range[s, :, 0], 0.0, atol=1e-12)
            np.testing.assert_allclose(res.force_range[s, :, 1], res.tau[s, 0] / b, rtol=1e-9)


@_needs(THIRD)
def test_resultant_ranges_on_the_bh280():
    path = THIRD / "barrett_bh280" / "bh280.urdf"
    hand = hm.Hand.from_urdf(path, package_dirs=[path.parent])
    for name, finger in hand.fingers.items():
        est = hm.ContactEstimator(finger, transmission=[0.01], method="resultant")
        res = est.estimate([[0.8], [1.2]], 20.0)
        assert res.underdetermined.all() and not res.determined.any(), name
        for s, q in enumerate((0.8, 1.2)):
            ref = _lp_range(finger.reduced_jacobian([q])[0], res.tau[s, 0])
            np.testing.assert_allclose(res.force_range[s], ref, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------- 8, 9: names
def test_cli_names_the_friction_flag(tmp_path, capsys):
    src = logs.write_log(
        tmp_path / "log.csv",
        logs.Log(
            time=np.arange(2) * 0.01, force=np.full(2, 6.0), theta=np.tile([0.6, 0.8, 1.0], (2, 1))
        ),
    )
    argv = ["estimate", "--model", str(MODEL), "--log", str(src), "--out", str(tmp_path / "f.csv")]
    assert cli.main([*argv, "--method", "friction_cone"]) == 2
    err = capsys.readouterr().err
    assert "--method friction_cone needs --friction MU" in err and "friction=" not in err
    assert cli.main([*argv, "--method", "friction_cone", "--friction", "-1"]) == 2
    err = capsys.readouterr().err
    assert "--friction -1.0: must be a coefficient >= 0" in err and "friction=" not in err


def test_an_unknown_method_is_one_error_type_everywhere():
    mf = modelfile.load(MODEL)
    finger = mf.finger()
    with pytest.raises(ParameterError, match="unknown method 'papr'; choose one of .*paper") as a:
        mf.estimator(method="papr", finger=finger)
    with pytest.raises(ParameterError, match="unknown method 'papr'; choose one of .*paper") as b:
        hm.ContactEstimator(finger, transmission=softhand.DEFAULTS.r, method="papr")
    assert type(a.value) is type(b.value) is ParameterError
    hand_mf = modelfile.load(ROOT / "urdf" / "softhand_hand.toml")
    with pytest.raises(ParameterError, match="unknown method 'papr'") as c:
        hand_mf.hand_estimator(method="papr")
    assert type(c.value) is ParameterError


# ---------------------------------------------------------------------- 10: documented
def test_the_log_format_documents_the_coordinate_columns():
    doc = " ".join((logs.__doc__ or "").split())
    assert "one column per coordinate of ``hand.coordinate_names``" in doc
    assert "``finger_joint [rad]``" in doc and "handmodel.sensing.coordinates" in doc
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert "`finger_joint [rad]`" in readme
