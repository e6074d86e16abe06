"""The readings of Sec. V (Fig. 4): error measures on hand-made cases, the moment and
gamma readings against independent derivations, and the readings table."""

import json
import math

import numpy as np
import pytest

import handmodel as hm
from handmodel.cli import main
from handmodel.paper import fig4
from handmodel.paper import fig4_readings as fr
from handmodel.paper._error_measures import MEASURES, error_index


def test_error_measures_on_a_hand_made_case():
    """Phalanx 1 loaded with N = 1 N, T = 0.5 N; the estimate is [0.2, 1.0, 0] N."""
    lam, j, N, T = np.array([0.2, 1.0, 0.0]), 1, 1.0, 0.5
    size = math.sqrt(1.0 + 0.25)
    expected = {
        "stacked": math.sqrt(0.2**2 + 0.0 + 0.0 + 0.5**2) / size,
        "loaded": 0.5 / size,
        "max": 0.5 / size,  # the loaded phalanx's 0.5 beats the spurious 0.2
        "normal": 0.2 / 1.0,
        "magnitude": math.sqrt(0.2**2 + (1.0 - size) ** 2) / size,
    }
    for name, value in expected.items():
        assert error_index(name, lam, j, N, T) == pytest.approx(value, rel=1e-14), name
    assert set(expected) == set(MEASURES)


def test_error_measures_when_the_estimate_moves_the_force():
    """Phalanx 0 loaded with 0.5 N normal only; the estimate puts it on phalanges 1, 2."""
    lam, j, N, T = np.array([0.0, 0.3, 0.9]), 0, 0.5, 0.0
    every = math.sqrt(0.5**2 + 0.3**2 + 0.9**2) / 0.5
    assert error_index("stacked", lam, j, N, T) == pytest.approx(every)
    assert error_index("normal", lam, j, N, T) == pytest.approx(every)
    assert error_index("magnitude", lam, j, N, T) == pytest.approx(every)
    assert error_index("loaded", lam, j, N, T) == pytest.approx(1.0)
    assert error_index("max", lam, j, N, T) == pytest.approx(0.9 / 0.5)


def test_error_measures_order_and_exactness():
    rng = np.random.default_rng(3)
    lam = rng.uniform(0, 1, (200, 3))
    N, T = rng.uniform(0.2, 1, 200), rng.uniform(-0.5, 0.5, 200)
    for j in range(3):
        stacked = error_index("stacked", lam, j, N, T)
        assert np.all(stacked >= error_index("max", lam, j, N, T) - 1e-15)
        assert np.all(error_index("max", lam, j, N, T) >= error_index("loaded", lam, j, N, T))
        exact = np.zeros((200, 3))
        exact[:, j] = N
        for name in MEASURES:
            assert np.max(error_index(name, exact, j, N, 0.0 * T)) == 0.0
    with pytest.raises(hm.ParameterError, match="unknown error measure 'l2'"):
        error_index("l2", lam, 0, N, T)


def _tiny(**kw):
    return fig4.Fig4Setup(
        gammas=(0.0, 0.3),
        forces=(0.25, 0.75),
        tendon=(25.0, 75.0),
        moments=(-2e-3, 0.0, 2e-3),
        **kw,
    )


@pytest.fixture(scope="module")
def by_moment():
    return {w: fig4.fig4_sweep(_tiny(moment_on=w), progress=False) for w in fig4.MOMENT_READINGS}


def test_a_moment_on_the_proximal_phalanx_shifts_its_estimate_by_2M_over_a11(by_moment):
    """Eq. (23): a pure moment M on the proximal phalanx (positive: flexing the finger)
    loads only joint 1, by 2M (both halves of the rolling joint carry it). The balance
    r f - E + 2M = a11 F then reads r f - E = a11 (F - 2M / a11), so at gamma = 0 the
    estimate is F - 2M / a11, with a11 = D cos(q1/2) + L (q1 = 2 h1 the full angle)."""
    res = by_moment["phalanx"]
    s = res.setup
    h1 = res.q[0, 0, ..., 0]  # gamma = 0: (nF, nf, nM)
    a11 = s.D * np.cos(h1) + s.L
    F = np.asarray(s.forces)[:, None, None]
    M = np.asarray(s.moments)[None, None, :]
    expected = np.maximum(F - 2 * M / a11, 0.0)
    ok = ~res.at_stop[0, 0]
    assert ok.sum() >= 10
    np.testing.assert_allclose(res.estimate[0, 0, ..., 0][ok], expected[ok], atol=1e-9)
    np.testing.assert_allclose(res.estimate[0, 0, ..., 1:][ok], 0.0, atol=1e-9)


def test_moment_readings_coincide_where_they_must(by_moment):
    """A torque at the proximal joint is a moment on the proximal phalanx (its reaction
    goes to the base); a moment 'on the distal phalanx' is the phalanx reading when the
    distal phalanx is loaded. Elsewhere the readings differ."""
    ph, joint, distal = by_moment["phalanx"], by_moment["joint"], by_moment["distal"]
    np.testing.assert_allclose(joint.estimate[0], ph.estimate[0], atol=1e-10)
    np.testing.assert_allclose(distal.estimate[2], ph.estimate[2], atol=1e-10)
    moment = np.asarray(ph.setup.moments) != 0
    assert np.max(np.abs(joint.estimate[1] - ph.estimate[1])[..., moment, :]) > 1e-3
    assert np.max(np.abs(distal.estimate[0] - ph.estimate[0])[..., moment, :]) > 1e-3
    # without moment the readings are one and the same physics
    m0 = ph.setup.moments.index(0.0)
    np.testing.assert_allclose(joint.estimate[..., m0, :], ph.estimate[..., m0, :], atol=1e-12)


def test_gamma_readings_set_the_force():
    tangent, angle = _tiny(), _tiny(gamma_form="angle")
    F, g = np.array([0.5, 0.5]), np.array([0.0, 0.3])
    n, t = fig4.true_force(tangent, F, g)
    np.testing.assert_allclose(n, F)
    np.testing.assert_allclose(t, F * np.sin(g))
    n, t = fig4.true_force(angle, F, g)
    np.testing.assert_allclose(np.hypot(n, t), F)
    np.testing.assert_allclose(np.arctan2(t, n), g)


def test_setup_rejects_unknown_readings():
    with pytest.raises(hm.ParameterError, match="moment_on must be one of"):
        fig4.Fig4Setup(moment_on="tip")
    with pytest.raises(hm.ParameterError, match="gamma_form must be one of"):
        fig4.Fig4Setup(gamma_form="cos")
    with pytest.raises(hm.ParameterError, match="geometry must be one of"):
        fr.Reading(geometry="human")
    with pytest.raises(hm.ParameterError, match="exclusion must be one of"):
        fr.score(fig4.fig4_sweep(_tiny(), progress=False), "stacked", "none")


def test_score_matches_the_fig4_summary_for_the_baseline():
    """The baseline reading is what fig4.py reports: same numbers through both paths."""
    res = fig4.fig4_sweep(_tiny(), progress=False)
    mine = fr.score(res, "stacked", "stops")
    theirs = res.summary()["ours"]
    for name in fig4.PHALANX_NAMES:
        assert mine[name]["worst_all_M"] == theirs[name]["worst_case_abs_gamma_le_0.3_all_M"]
        assert mine[name]["worst_M_0"] == theirs[name]["worst_case_abs_gamma_le_0.3_M_0"]
        assert mine[name]["error_at_0"] < 1e-9
        kept = np.isfinite(res.error[fig4.PHALANX_NAMES.index(name)]).mean()
        assert mine[name]["excluded"] == pytest.approx(1 - kept)


def test_scoring_stopped_cases_keeps_more_and_invalid_keeps_fewer():
    res = fig4.fig4_sweep(_tiny(), progress=False)
    stops, scored = fr.score(res, "stacked", "stops"), fr.score(res, "stacked", "scored")
    invalid = fr.score(res, "stacked", "stops_invalid")
    assert res.at_stop[2].any()  # the distal cases reach a stop on this grid
    assert scored["distal"]["excluded"] == 0.0 < stops["distal"]["excluded"]
    for name in fig4.PHALANX_NAMES:
        assert invalid[name]["excluded"] >= stops[name]["excluded"]


def test_readings_table_and_verdicts():
    readings = [fr.BASELINE, fr.Reading(measure="loaded"), fr.Reading(geometry="long")]
    res = fr.fig4_readings(True, progress=False, readings=readings)
    assert len(res.rows) == 3 and res.max_residual < 1e-10
    for row in res.rows:
        worst = [row["numbers"][n]["worst_all_M"] for n in fig4.PHALANX_NAMES]
        assert row["verdict"]["worst_all_M_below_bound"] == all(w < 0.5 for w in worst)
        assert all(row["numbers"][n]["error_at_0"] < 1e-9 for n in fig4.PHALANX_NAMES)
    table = res.table()
    assert "| paper | < 0.5 / < 0.5 / < 0.5 |" in table
    assert "measure = loaded" in table and "geometry = long" in table
    # the loaded-phalanx measure cannot exceed the stacked one, case by case
    base, loaded = res.row(fr.BASELINE), res.row(readings[1])
    for n in fig4.PHALANX_NAMES:
        assert loaded["numbers"][n]["worst_all_M"] <= base["numbers"][n]["worst_all_M"] + 1e-12
    with pytest.raises(hm.ParameterError, match="was not run"):
        res.row(fr.Reading(moment_on="joint"))
    with pytest.raises(hm.ParameterError, match="readings is empty"):
        fr.fig4_readings(True, progress=False, readings=[])


def test_cli_reproduce_fig4_readings_quick(tmp_path):
    assert (
        main(["reproduce", "fig4_readings", "--quick", "--no-progress", "--out", str(tmp_path)])
        == 0
    )
    data = json.loads((tmp_path / "fig4_readings.json").read_text())
    assert data["counts"]["readings"] == len(data["rows"]) == 5 * 3 * 2 * 3 * 3
    assert data["baseline"] == {
        "measure": "stacked",
        "moment_on": "phalanx",
        "gamma_form": "tangent",
        "geometry": "bundled",
        "exclusion": "stops",
    }
    assert (tmp_path / "fig4_readings.md").read_text().startswith("| reading")
