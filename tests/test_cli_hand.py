"""The command line on whole hands (the bundled urdf/softhand_hand.toml) and fingers
through one code path: info, estimate, calibrate, view, plot; forces files checked
against their model; missing extras named before any work."""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pytest
from conftest import ROOT

import handmodel as hm
from handmodel import cli, modelfile
from handmodel.cli import plot as plot_cmd
from handmodel.cli._target import load_target
from handmodel.cli.view import trajectory
from handmodel.designs import softhand
from handmodel.sensing import logs
from handmodel.sensing.tables import read_table
from handmodel.sim.quasistatic import QuasiStaticSolver, equilibrium

HAND = ROOT / "urdf" / "softhand_hand.toml"
FINGER = ROOT / "urdf" / "softhand_finger.toml"
G = np.array([0.0, 0.0, -9.81])


@pytest.fixture(scope="module")
def target():
    return load_target(str(HAND))


@pytest.fixture(scope="module")
def grasp(target, tmp_path_factory):
    """A hand log with known forces: each sample's posture is every finger's quasi-static
    equilibrium under the tendon force and normal forces at the midpoints (H1*, H2*)."""
    out = tmp_path_factory.mktemp("hand_grasp")
    rng = np.random.default_rng(3)
    ests = target.estimators()
    T = 6
    f = np.linspace(7.0, 8.0, T)
    lam = rng.uniform(0.05, 0.25, (T, target.m))
    theta = np.zeros((T, target.m))
    ps = target.phalanx_slices
    for k, fi in target.fingers.items():
        e = ests[k]
        for s in range(T):
            q = equilibrium(fi, e.elastic, e.transmission, f[s], lam[s, ps[k]], G)
            theta[s, ps[k]] = fi.relative_angles(q)
    lam[1, :] = 0.0  # one sample without contact
    for k, fi in target.fingers.items():
        e = ests[k]
        q = QuasiStaticSolver(fi, e.elastic, e.transmission).free_closure(f[1], G).q
        theta[1, ps[k]] = fi.relative_angles(q)
    log = logs.Log(time=np.arange(T) * 0.01, force=f, theta=theta)
    logs.write_log(out / "grasp.npz", log)
    return out, lam


def _run(argv, capsys):
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_info_on_the_bundled_hand_lists_fingers_and_their_terms(capsys):
    rc, out, _ = _run(["info", HAND], capsys)
    assert rc == 0
    assert "a hand with 5 finger(s)" in out
    for name in ("thumb", "index", "middle", "ring", "little"):
        assert f"finger {name!r}" in out
    assert out.count("transmission r [m]: [0.008, 0.008, 0.008]") == 4
    assert out.count("transmission r [m]: [0.008, 0.008]\n") == 1  # the thumb's
    assert "'k': (230.0, 340.0)" in out  # the thumb takes the first two coordinates


def test_estimate_on_the_bundled_hand_recovers_the_forces(grasp, target, capsys):
    out, lam = grasp
    forces = out / "forces.npz"
    argv = ["estimate", "--model", HAND, "--log", out / "grasp.npz", "--out", forces]
    rc, text, err = _run([*argv, "--method", "paper"], capsys)  # H1*/H2* hold here
    assert rc == 0, err
    assert "6 samples, 6 valid" in text
    table = read_table(forces)
    got = np.column_stack([table.column(f"lambda{j + 1}") for j in range(target.m)])
    np.testing.assert_allclose(got, lam, atol=1e-8)
    assert table.meta["phalanges"].split() == list(target.phalanges)
    assert table.meta["fingers"] == "thumb:2 index:3 middle:3 ring:3 little:3"
    # the same log through the library, finger by finger: the same numbers
    ests = target.estimators()
    q = target.from_relative_angles(table.data[:, 2 : 2 + target.m])
    for k, s in target.coordinate_slices.items():
        res = ests[k].estimate(q[:, s], table.column("force"), g=G)
        np.testing.assert_allclose(got[:, target.phalanx_slices[k]], res.forces, atol=1e-12)


def test_estimate_on_a_hand_names_a_log_of_the_wrong_size(tmp_path, capsys):
    log = logs.Log(time=[0.0, 0.01], force=[5.0, 5.0], theta=np.full((2, 3), 0.5))
    logs.write_log(tmp_path / "finger.csv", log)
    out = tmp_path / "forces.csv"
    rc, _, err = _run(
        ["estimate", "--model", HAND, "--log", tmp_path / "finger.csv", "--out", out], capsys
    )
    assert rc == 2 and not out.exists()
    assert "the model has 14 phalanges (thumb 2, index 3" in err and "theta4" in err


def test_calibrate_on_the_bundled_hand_recovers_every_finger(target, tmp_path, capsys):
    """A free closure of the hand, the model's ligaments: the fit returns k, P per
    finger, written as one parameters file over the hand's coordinates."""
    ests = target.estimators()
    f = np.linspace(1.0, 7.5, 60)  # [N]: every finger off its stops
    theta = np.zeros((len(f), target.m))
    for k, fi in target.fingers.items():
        e = ests[k]
        eq = QuasiStaticSolver(fi, e.elastic, e.transmission).free_closure(f, G)
        assert np.all(eq.converged) and not np.any(eq.at_limit)
        theta[:, target.phalanx_slices[k]] = fi.relative_angles(eq.q)
    logs.write_log(
        tmp_path / "free.npz", logs.Log(time=np.arange(len(f)) * 0.1, force=f, theta=theta)
    )
    # start from other k, P: the fit must find the model's own
    start = tmp_path / "start.toml"
    text = HAND.read_text().replace(
        'urdf = "softhand_hand.urdf"', f'urdf = "{HAND.with_suffix(".urdf")}"'
    )
    start.write_text(text.replace("k = [230.0", "k = [999.0").replace("P = [0.72", "P = [2.0"))
    params = tmp_path / "params.toml"
    rc, out, err = _run(
        ["calibrate", "--model", start, "--log", tmp_path / "free.npz", "--out", params,
         "--plot", tmp_path / "fig9.png"],
        capsys,
    )  # fmt: skip
    assert rc == 0, err
    p = modelfile.load_params(params)
    d = softhand.DEFAULTS
    want_k = [v for fi in target.fingers.values() for v in d.k[: fi.n]]
    want_p = [v for fi in target.fingers.values() for v in d.P[: fi.n]]
    np.testing.assert_allclose(p["elastic"]["k"], want_k, rtol=1e-6)
    np.testing.assert_allclose(p["elastic"]["P"], want_p, rtol=1e-6)
    assert len(p["calibration"]["rms"]) == 14 and "finger index:" in out
    for k in target.fingers:
        assert (tmp_path / f"fig9_{k}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the parameters file is what estimate --params takes on this hand
    assert modelfile.load(start).with_elastic(p["elastic"]).hand_estimator() is not None


def test_view_replays_a_hand_forces_file_and_refuses_another_models(grasp, tmp_path, capsys):
    out, _ = grasp
    forces = out / "forces_view.npz"
    assert cli.main(["estimate", "--model", str(HAND), "--log", str(out / "grasp.npz"),
                     "--out", str(forces)]) == 0  # fmt: skip
    page = tmp_path / "hand.html"
    rc, text, err = _run(
        ["view", "--model", HAND, "--log", forces, "--no-serve", "--out", page], capsys
    )
    assert rc == 0, err
    assert page.is_file() and "6 frames" in text
    # a finger's model: 3 phalanges against the file's 14
    page2 = tmp_path / "finger.html"
    rc, _, err = _run(
        ["view", "--model", FINGER, "--log", forces, "--no-serve", "--out", page2], capsys
    )
    assert rc == 2 and not page2.exists()
    assert "14 lambda column(s)" in err and "has 3 phalanges" in err and "lambda4" in err


def test_view_names_the_phalanx_of_a_forces_file_from_another_finger(tmp_path, capsys):
    """Same number of phalanges, other links: refused, naming the first mismatch."""
    n = 4
    log = logs.Log(
        time=np.arange(n) * 0.01, force=np.full(n, 6.0), theta=np.tile([0.6, 0.8, 1.0], (n, 1))
    )
    logs.write_log(tmp_path / "log.csv", log)
    forces = tmp_path / "forces.csv"
    assert cli.main(["estimate", "--model", str(FINGER), "--log", str(tmp_path / "log.csv"),
                     "--out", str(forces)]) == 0  # fmt: skip
    (tmp_path / "other.urdf").write_text(softhand.finger_urdf(name="other"))
    other = tmp_path / "other.toml"
    other.write_text(FINGER.read_text().replace('"softhand_finger.urdf"', '"other.urdf"'))
    capsys.readouterr()
    rc, _, err = _run(
        ["view", "--model", other, "--log", forces, "--no-serve", "--out", tmp_path / "p.html"],
        capsys,
    )
    assert rc == 2
    assert "lambda1 is phalanx 'softhand_finger_proximal_link' in the forces file" in err
    assert "'other_proximal_link'" in err and "handmodel estimate --model" in err
    # plot --model makes the same check
    rc, _, err = _run(["plot", forces, "--out", tmp_path / "f.png", "--model", other], capsys)
    assert rc == 2 and "another model" in err and not (tmp_path / "f.png").exists()


def test_view_takes_calibrated_parameters(tmp_path):
    """--params replaces the model's elastic field for a sensor log's estimate: the
    forces equal the library's with those parameters, and differ from the model's own."""
    n = 3
    theta = np.tile([0.6, 0.8, 1.0], (n, 1))
    log = logs.Log(time=np.arange(n) * 0.01, force=np.full(n, 8.0), theta=theta)
    logs.write_log(tmp_path / "log.csv", log)
    el = hm.SoftHandLigament([150.0, 200.0, 180.0], [0.3, 0.4, 0.5], [0.008] * 3, [0.5236] * 3)
    modelfile.save_params(tmp_path / "params.toml", el)
    t_own = load_target(str(FINGER))
    t_cal = load_target(str(FINGER), params=str(tmp_path / "params.toml"))
    _, q, forces = trajectory(t_cal, str(tmp_path / "log.csv"))
    finger = t_cal.drawn
    ref = hm.ContactEstimator(finger, el, softhand.DEFAULTS.r).estimate(q, np.full(n, 8.0), g=G)
    np.testing.assert_allclose(forces, ref.forces, atol=1e-12)
    _, _, own = trajectory(t_own, str(tmp_path / "log.csv"))
    assert np.max(np.abs(own - forces)) > 1e-3


def test_view_params_need_a_model_file(tmp_path, capsys):
    rc, _, err = _run(
        ["view", "--model", ROOT / "urdf" / "softhand_finger.urdf", "--params",
         tmp_path / "p.toml", "--no-serve", "--out", tmp_path / "p.html"],
        capsys,
    )  # fmt: skip
    assert rc == 2 and "--params needs a model file (TOML)" in err


def test_plot_draws_a_png_with_invalid_samples_shaded(grasp, tmp_path, capsys):
    out, _ = grasp
    forces = out / "forces_plot.csv"
    assert cli.main(["estimate", "--model", str(HAND), "--log", str(out / "grasp.npz"),
                     "--out", str(forces)]) == 0  # fmt: skip
    png = tmp_path / "forces.png"
    rc, text, err = _run(["plot", forces, "--out", png, "--model", HAND], capsys)
    assert rc == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "wrote" in text


def test_invalid_spans_cover_each_run_of_invalid_samples():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    valid = np.array([True, False, False, True, True, False])
    assert plot_cmd._invalid_spans(t, valid) == [(0.5, 2.5), (4.5, 5.0)]
    assert plot_cmd._invalid_spans(t, np.ones(6, bool)) == []


def test_plot_is_drawn_from_the_forces_file(tmp_path):
    """The figure's lines are the file's lambda columns, labelled with its phalanges, and
    the shaded spans the invalid runs (read back from the Axes before rendering)."""
    import matplotlib

    matplotlib.use("Agg")
    header = ["time [s]", "lambda1 [N]", "lambda2 [N]", "valid [-]"]
    data = np.array([[0, 0.1, 0.2, 1], [1, 0.3, 0.1, 0], [2, 0.2, 0.0, 1]], float)
    from handmodel.sensing.logs import write_table

    write_table(tmp_path / "f.csv", header, data, {"phalanges": "a_link b_link"})
    seen = {}
    from matplotlib.figure import Figure

    orig = Figure.savefig

    def spy(self, *a, **k):
        ax = self.axes[0]
        seen["lines"] = [(ln.get_label(), ln.get_ydata().tolist()) for ln in ax.get_lines()]
        seen["spans"] = len(ax.patches)
        return orig(self, *a, **k)

    Figure.savefig = spy
    try:
        plot_cmd.figure_png(read_table(tmp_path / "f.csv"), "t")
    finally:
        Figure.savefig = orig
    assert seen["lines"] == [("1: a_link", [0.1, 0.3, 0.2]), ("2: b_link", [0.2, 0.1, 0.0])]
    assert seen["spans"] == 1


def _hide(monkeypatch, package):
    real = importlib.util.find_spec

    def fake(name, *a, **k):
        return None if name == package else real(name, *a, **k)

    monkeypatch.setattr(importlib.util, "find_spec", fake)


def test_plot_without_matplotlib_says_so_before_reading(monkeypatch, tmp_path, capsys):
    _hide(monkeypatch, "matplotlib")
    rc, _, err = _run(["plot", tmp_path / "missing.csv", "--out", tmp_path / "f.png"], capsys)
    assert rc == 2 and not (tmp_path / "f.png").exists()
    assert "'matplotlib'" in err and "pip install 'handmodel[plot]'" in err
    assert "missing.csv" not in err  # named before the file is even read


@pytest.mark.parametrize("command", ["estimate", "calibrate"])
def test_sensing_extra_is_named_for_an_imu_log_only(
    monkeypatch, tmp_path, capsys, command, softhand_finger
):
    """Postures from IMUs need the filter's package, named before any work and any
    write; encoders need no filter, whatever ``--filter`` says."""
    from handmodel.sensing import logs, synthetic

    _hide(monkeypatch, "vqf")
    t = np.arange(30) / 100.0
    q = np.linspace([0.1, 0.1, 0.1], [0.3, 0.4, 0.5], 30)
    f = np.linspace(3.0, 6.0, 30)
    imu = logs.write_log(
        tmp_path / "imu.csv", synthetic.synthetic_log(softhand_finger, t, q, f, G)
    )
    enc = tmp_path / "enc.csv"
    full = synthetic.synthetic_log(softhand_finger, t, q, f, G, encoders=True)
    logs.write_log(enc, dataclasses.replace(full, imus=(), acc=None, gyr=None))
    out = tmp_path / "out.toml"
    argv = [command, "--model", FINGER, "--out", out]
    rc, _, err = _run([*argv, "--log", imu], capsys)
    assert rc == 2 and not out.exists()
    assert "'vqf'" in err and "pip install 'handmodel[sensing]'" in err
    assert "--filter mahony needs nothing more" in err
    rc, _, err = _run([*argv, "--log", imu, "--filter", "mahony"], capsys)
    assert "'vqf'" not in err  # the filter that needs nothing more goes on to the work
    if command == "estimate":
        rc, _, err = _run([*argv, "--log", enc], capsys)
        assert rc == 0 and out.exists(), err


def test_calibrate_plot_needs_matplotlib_up_front(monkeypatch, tmp_path, capsys):
    _hide(monkeypatch, "matplotlib")
    argv = ["calibrate", "--model", HAND, "--log", tmp_path / "missing.csv", "--out",
            tmp_path / "p.toml", "--plot", tmp_path / "fig.png"]  # fmt: skip
    rc, _, err = _run(argv, capsys)
    assert rc == 2 and "pip install 'handmodel[plot]'" in err and "missing.csv" not in err


def test_every_command_is_one_module_and_plot_is_registered():
    assert "handmodel.cli.plot" in cli.COMMAND_MODULES
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"info", "estimate", "calibrate", "view", "plot"} <= set(sub.choices)


def test_a_library_warning_is_one_line_on_stderr(monkeypatch, capsys):
    """No file name, line number or source line of the library in a command's output."""
    import warnings

    from handmodel.cli import info
    from handmodel.exceptions import LimitsWarning

    def run(args):
        warnings.warn("joint 'j1': limits contradict\n its leader's", LimitsWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(info, "run", run)
    rc, _, err = _run(["info", FINGER], capsys)
    assert rc == 0
    assert (
        err == "handmodel: warning (LimitsWarning): joint 'j1': limits contradict its leader's\n"
    )


def test_a_log_given_as_the_model_is_named_as_a_log(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text("time [s],force [N]\n0,1\n")
    rc, _, err = _run(["info", log], capsys)
    assert rc == 2 and "log or forces file (CSV), not a model" in err and ".toml" in err
