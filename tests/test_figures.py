"""Fig. 3 and Fig. 4 reproductions, and the ``reproduce`` command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import handmodel as hm
from handmodel.cli import main
from handmodel.cli import reproduce as repro
from handmodel.paper import fig3 as paper_fig3
from handmodel.paper import fig4 as paper_fig4
from handmodel.sim import Loads, QuasiStaticSolver


@pytest.fixture(scope="module")
def fig3():
    return paper_fig3.fig3_case()


def test_fig3_geometry_is_a_sphere_grasp(fig3):
    fg = fig3.finger
    pts = fg.contact_points(fig3.q)
    dirs = fg.contact_directions(fig3.q)
    # every midpoint is on the sphere and its palmar normal points at the centre
    np.testing.assert_allclose(np.linalg.norm(pts - fig3.centre, axis=1), fig3.radius, rtol=1e-12)
    to_centre = (fig3.centre - pts) / fig3.radius
    np.testing.assert_allclose(to_centre, dirs, atol=1e-12)


def test_fig3_paper_estimate_recovers_both_forces(fig3):
    np.testing.assert_allclose(fig3.paper, [0.0, fig3.F, fig3.F], atol=1e-12)


def test_fig3_naive_estimate_is_not_the_true_load(fig3):
    mags = fig3.pinv_magnitudes
    k = int(np.argmax(mags))
    assert k == 2  # the distal phalanx carries the largest naive force, as in the paper
    # its line of action crosses the distal axis beyond the tip: |offset| > L/2 ...
    assert abs(fig3.pinv_offset[k]) > fig3.L / 2
    # ... yet, at lc = L, it still meets the distal body (the box is 14 mm thick); the
    # two smaller forces miss theirs (see tests/test_planes.py for the lc dependence)
    assert not fig3.pinv_off_phalanx[k] and fig3.pinv_off_phalanx[:2].all()
    # and it is not the pair of unit forces: the naive estimate is a different load
    assert not np.allclose(mags, [0.0, fig3.F, fig3.F], atol=0.1)
    # the naive wrenches do explain the joint torques (minimum norm, exact)
    fg = fig3.finger
    _, rot, jac = fg.kinematics(fig3.q)
    u = np.einsum("kij,kj->ki", rot[0], np.array([p.direction for p in fg.phalanx_info]))
    n = fg.contact_directions(fig3.q)
    _, _, Jp = fg.contact_frames(fig3.q)
    W = fig3.pinv_wrenches
    F = W[:, :1] * u + W[:, 1:2] * n
    tau = np.einsum("kc,kci->i", F, Jp[0]) + np.einsum(
        "k,c,kci->i", W[:, 2], fg.flexion_axis, jac[0, :, 3:]
    )
    np.testing.assert_allclose(tau, fig3.tau, atol=1e-12)


def test_fig3_posture_is_the_equilibrium_of_its_springs(fig3):
    """The linear springs of the Fig. 3 finger hold the posture under the two forces:
    the quasi-static solver finds it again from a different start."""
    fg = fig3.finger
    tau = fig3.tau
    r = np.full(3, 0.02)
    spring = hm.LinearSpring((r * 10.0 - tau) / fig3.q)
    solver = QuasiStaticSolver(fg, spring, r)
    eq = solver.equilibrium(
        10.0, Loads.from_contact_forces(fg, fig3.true_forces), q0=[0.3, 0.3, 0.3]
    )
    assert eq.converged and eq.interior
    np.testing.assert_allclose(eq.q, fig3.q, atol=1e-10)


@pytest.fixture(scope="module")
def sweep():
    return paper_fig4.fig4_sweep(paper_fig4.Fig4Setup.quick(), progress=False)


def test_fig4_error_is_zero_at_gamma_0_without_moment(sweep):
    s = sweep.setup
    g0, m0 = s.gammas.index(0.0), s.moments.index(0.0)
    e = sweep.error[:, g0, :, :, m0]
    kept = np.isfinite(e)
    assert kept.sum() >= 8  # most of these cases are off the stops
    assert np.nanmax(e) < 1e-9
    assert sweep.max_residual < 1e-10


def test_fig4_error_is_at_least_the_tangential_part(sweep):
    """The estimate is normal-only, so eq. (21) is bounded below by the tangential
    share |sin g| / sqrt(1 + sin^2 g) of the true force; it grows off gamma = 0."""
    g = np.asarray(sweep.setup.gammas)
    bound = np.abs(np.sin(g)) / np.sqrt(1 + np.sin(g) ** 2)
    e = sweep.error
    ok = np.isfinite(e)
    lower = np.broadcast_to(bound[None, :, None, None, None], e.shape)
    assert np.all(e[ok] >= lower[ok] - 1e-12)
    curves = sweep.curves()
    for name in paper_fig4.PHALANX_NAMES:
        mean = curves[name]["mean"]
        assert mean[0] > 0.2 and mean[-1] > 0.2  # |gamma| = pi/4


def test_fig4_moment_breaks_exactness(sweep):
    s = sweep.setup
    g0 = s.gammas.index(0.0)
    e = sweep.error[:, g0][..., [s.moments.index(-2e-3), s.moments.index(2e-3)]]
    assert np.nanmin(e) > 1e-3


def test_fig4_stop_cases_are_excluded_and_counted(sweep):
    assert np.all(np.isnan(sweep.error[sweep.at_stop]))
    summary = sweep.summary()
    assert summary["ours"]["distal"]["excluded_at_stop"] == int(sweep.at_stop[2].sum())
    assert summary["paper"]["largest_mean_error"]["distal"] == 1.0


def test_fig4_setup_validation():
    with pytest.raises(hm.ParameterError, match="moments must include 0"):
        paper_fig4.Fig4Setup(moments=(1e-3,))
    with pytest.raises(hm.ParameterError):
        paper_fig4.Fig4Setup(forces=(-1.0,))


def test_cli_reproduce_writes_figures(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert main(["reproduce", "fig3", "--out", str(tmp_path)]) == 0
    assert main(["reproduce", "fig4", "--quick", "--no-progress", "--out", str(tmp_path)]) == 0
    for name in ("fig3.png", "fig3.json", "fig4.png", "fig4.json"):
        assert (tmp_path / name).stat().st_size > 0
    data = json.loads((tmp_path / "fig4.json").read_text())
    assert "R_e" in data["reading"] and "paper" in data["summary"]
    fig3 = json.loads((tmp_path / "fig3.json").read_text())
    assert fig3["pinv"]["off_phalanx"] == [True, True, False]
    assert fig3["setup"]["lc_m"] == fig3["setup"]["L_m"]
    boxes = fig3["setup"]["phalanx_collision_shapes"]
    assert [len(v) for v in boxes.values()] == [1, 1, 1]
    assert all(v[0]["kind"] == "box" for v in boxes.values())
    assert [r["lc_m"] for r in fig3["lc_sweep"]] == list(paper_fig3.LC_SWEEP)
    assert math.isclose(fig3["paper_estimate_N"][1], 1.0, abs_tol=1e-12)


def test_cli_unknown_reproduction(tmp_path, capsys):
    assert main(["reproduce", "fig99", "--out", str(tmp_path)]) == 2
    assert "fig3" in capsys.readouterr().err


def test_registering_a_reproduction_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(repro.REPRODUCTIONS, "fig3again", repro.REPRODUCTIONS["fig3"])
    assert repro.resolve("fig3again") is paper_fig3.reproduce_fig3
