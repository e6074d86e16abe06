"""The estimator comparison (handmodel.paper.compare) on a small draw."""

from __future__ import annotations

import json

import numpy as np
import pytest

from handmodel.paper import compare

pytest.importorskip("matplotlib")  # the figure needs the plot extra


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    data = compare.run_comparison(out, n_cases=12, seed=3, grasps=False, verbose=False)
    return out, data


def test_writes_table_and_figure(small_run):
    out, data = small_run
    for name in ("compare.json", "compare.md", "compare.png"):
        assert (out / name).stat().st_size > 0
    assert json.loads((out / "compare.json").read_text())["results"] == data["results"]
    md = (out / "compare.md").read_text()
    for label in compare.estimator_specs(0.5):
        assert md.count(f"| {label} |") == len(compare.FAMILIES)


def test_exact_where_the_paper_hypotheses_hold(small_run):
    """Quasi-static equilibria with midpoint normal forces: the estimators built on
    H1*/H2* (and the relaxed ones, which must not do worse) recover them."""
    _, data = small_run
    worst = data["goal"]["paper_hypotheses_max_relative_error"]
    for label in ("paper", "nnls", "friction_cone", "located"):
        assert worst[label] < 1e-9
    assert worst["pinv"] > 0.1  # the naive baseline does not


def test_metrics_are_in_range(small_run):
    _, data = small_run
    for fam, rows in data["results"].items():
        assert data["setup"]["cases_kept"][fam] > 0
        for r in rows.values():
            assert 0 <= r["detection_accuracy"] <= 1
            assert np.isfinite(r["relative_error_median"]) and r["relative_error_median"] >= 0
            assert r["time_per_sample_ms"] > 0
    # one contact per case: a per-phalanx breakdown is given
    assert len(data["results"]["single_relaxed"]["paper"]["relative_error_median_by_phalanx"]) == 3


def test_relaxed_cases_respect_their_constraints():
    rng = np.random.default_rng(0)
    cases = compare.quasistatic_cases("multi_relaxed", 10, rng)
    on = np.isfinite(cases.location)
    assert np.all((cases.location[on] >= 0) & (cases.location[on] <= 1))
    tangential = np.sqrt(np.maximum(np.sum(cases.vectors**2, axis=-1) - cases.normal**2, 0))
    assert np.all(tangential <= cases.mu * cases.normal + 1e-12)


def test_single_relaxed_cases_keep_as_many_cases_per_phalanx():
    from handmodel.paper import cases as paper_cases

    assert compare.quasistatic_cases is paper_cases.quasistatic_cases
    cases = paper_cases.quasistatic_cases("single_relaxed", 30, np.random.default_rng(1))
    touched = np.argmax(np.isfinite(cases.location), axis=1)
    counts = np.bincount(touched, minlength=cases.finger.m)
    assert cases.size > 0 and np.all(counts == counts[0])


def test_reproduction_json_writer_takes_numpy_values(tmp_path):
    from handmodel.paper._common import write_json, write_text

    path = write_json(tmp_path / "out" / "x.json", {"a": np.arange(3), "b": np.float64(0.5)})
    assert json.loads(path.read_text()) == {"a": [0, 1, 2], "b": 0.5}
    assert write_text(tmp_path / "t.md", "# t\n").read_text() == "# t\n"
    from handmodel.designs import softhand

    finger = softhand.finger()
    normals, along = finger.contact_directions_local, finger.phalanx_directions
    np.testing.assert_allclose(np.einsum("kc,kc->k", normals, along), 0.0, atol=1e-12)
