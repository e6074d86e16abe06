"""The estimation-method registry: every method, its options, its details."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import handmodel as hm
from handmodel.designs import softhand
from handmodel.estimation import estimator as estimator_module
from handmodel.estimation import methods, streaming
from handmodel.estimation.methods import METHODS, Method, Option, method_names
from handmodel.estimation.problem import PinvDetails, RelaxedDetails

P = softhand.DEFAULTS
MU = 0.5
#: Options each method needs in these tests (required ones, or to exercise friction).
OPTIONS = {"friction_cone": {"friction": MU}, "located": {"friction": MU}}
#: Methods that recover forces satisfying H1*/H2* exactly; the others are baselines
#: (``pinv``), a coarser contact model (``resultant``: one force per finger) or a
#: posterior mean under a learned prior (``auto``: exact only where the prior allows).
EXACT = {"paper", "nnls", "friction_cone", "located"}
INEXACT = {"pinv", "resultant", "auto"}


def _estimator(finger, method, **kw):
    kw = {**OPTIONS.get(method, {}), **kw}
    return hm.ContactEstimator(finger, P.ligament(), P.r, method=method, **kw)


def _exact_case(finger, rng, count=8):
    """Postures and midpoint normal forces (H1*, H2*), and the problem they solve."""
    q = rng.uniform(finger.lower + 0.05, finger.upper - 0.05, size=(count, finger.n))
    lam = rng.uniform(0.2, 1.0, size=(count, finger.m))
    return q, lam


def _solve_exact(est, q, lam):
    problem = est.build(q, 8.0)
    tau = np.einsum("nij,nj->ni", problem.A, lam)
    return est.solve(dataclasses.replace(problem, tau=tau))


def test_names_are_sorted_and_match_the_registry():
    names = method_names()
    assert names == tuple(sorted(names)) == tuple(sorted(METHODS))
    assert all(METHODS[n].name == n for n in names)
    assert estimator_module.METHODS == names
    assert set(names) == EXACT | INEXACT, "classify a new method in this test"


def test_docstrings_list_every_method():
    for name in method_names():
        assert f"``{name}``" in methods.__doc__
        for opt in METHODS[name].options:
            assert f"``{opt.name}``" in methods.__doc__


@pytest.mark.parametrize("name", method_names())
def test_every_method_solves_an_exact_case(softhand_finger, rng, name):
    q, lam = _exact_case(softhand_finger, rng)
    res = _solve_exact(_estimator(softhand_finger, name), q, lam)
    entry = METHODS[name]
    assert res.method == name
    assert res.forces.shape == lam.shape and np.all(res.forces >= 0)
    if entry.details is None:
        assert res.details is None
    else:
        assert isinstance(res.details, entry.details)
    if name in EXACT:
        np.testing.assert_allclose(res.forces, lam, rtol=0, atol=1e-9)
        assert np.all(res.is_consistent())
        np.testing.assert_allclose(res.vectors, lam[..., None] * res.directions, atol=1e-9)


def test_located_default_criterion_detects_the_paper_model(softhand_finger, rng):
    q, lam = _exact_case(softhand_finger, rng)
    res = _solve_exact(_estimator(softhand_finger, "located"), q, lam)
    assert np.all(res.details.levels == "fixed")
    np.testing.assert_allclose(res.details.tangential, 0.0, atol=1e-9)


def test_pinv_wrenches_explain_the_torques(softhand_finger, rng):
    q, lam = _exact_case(softhand_finger, rng, 1)
    res = _solve_exact(_estimator(softhand_finger, "pinv"), q, lam)
    assert isinstance(res.details, PinvDetails)
    np.testing.assert_array_equal(res.raw, res.details.wrenches[..., 1])
    assert res.details.line_offset.shape == res.details.off_phalanx.shape == lam.shape


def test_unknown_method_names_every_choice(softhand_finger):
    with pytest.raises(hm.ParameterError, match="choose one of") as info:
        hm.ContactEstimator(softhand_finger, transmission=P.r, method="magic")
    for name in method_names():
        assert name in str(info.value)
    with pytest.raises(hm.ParameterError, match="unknown method"):
        methods.get_method(None)


def test_unknown_option_names_the_valid_ones(softhand_finger):
    with pytest.raises(hm.ParameterError, match="unknown option 'critrion'") as info:
        _estimator(softhand_finger, "located", critrion="contacts")
    for name in ("criterion", "fit_tolerance", "friction", "characteristic_length"):
        assert name in str(info.value)
    with pytest.raises(hm.ParameterError, match="takes no option 'friction'; its options: none"):
        METHODS["paper"].configure({"friction": MU})


def test_options_are_validated_and_defaulted(softhand_finger):
    est = _estimator(softhand_finger, "located", friction=None)
    assert est.options["criterion"] == "parameters"
    assert est.options["fit_tolerance"] == 1e-6
    assert est.options["friction"] is None
    with pytest.raises(TypeError):
        est.options["friction"] = 1.0  # read-only
    assert METHODS["located"].configure({"friction": 1}) == {
        "friction": 1.0,
        "fit_tolerance": 1e-6,
        "criterion": "parameters",
        "solver": "auto",
    }
    with pytest.raises(hm.ParameterError, match="friction=mu"):
        METHODS["friction_cone"].configure({})
    with pytest.raises(hm.ParameterError, match="characteristic_length"):
        _estimator(softhand_finger, "pinv", characteristic_length=0.0)
    # another method's option is validated even where it is unused
    with pytest.raises(hm.ParameterError, match="criterion"):
        _estimator(softhand_finger, "paper", criterion="fewest")


@pytest.mark.parametrize("name", sorted(n for n in method_names() if METHODS[n].details))
def test_details_are_unbatched_for_one_sample(softhand_finger, rng, name):
    est = _estimator(softhand_finger, name)
    q = rng.uniform(0.1, 0.7, size=(2, softhand_finger.n))
    batch = est.estimate(q, 8.0)
    one = est.estimate(q[0], 8.0)
    assert one.forces.shape == (softhand_finger.m,)
    for field in dataclasses.fields(one.details):
        a, b = getattr(one.details, field.name), getattr(batch.details, field.name)
        if b is None:
            assert a is None
            continue
        assert a.shape == b.shape[1:], field.name
        if a.dtype == object:
            np.testing.assert_array_equal(a, b[0])
        else:
            np.testing.assert_allclose(a, b[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(one.vectors, batch.vectors[0], atol=1e-15)


def test_relaxed_vectors_include_the_tangential_force():
    d = RelaxedDetails(
        tangential=np.array([[0.5]]),
        tangents=np.array([[[1.0, 0.0, 0.0]]]),
        location=np.ones((1, 1)),
    )
    est = hm.Estimate(
        method="located",
        forces=np.array([[2.0]]),
        raw=np.array([[2.0]]),
        tau=np.zeros((1, 1)),
        residual=np.zeros((1, 1)),
        condition=np.ones(1),
        ill_conditioned=np.zeros(1, bool),
        out_of_limits=np.zeros(1, bool),
        clipped=np.zeros((1, 1), bool),
        valid=np.ones(1, bool),
        points=np.zeros((1, 1, 3)),
        directions=np.array([[[0.0, 0.0, 1.0]]]),
        details=d,
    )
    np.testing.assert_array_equal(est.vectors, [[[0.5, 0.0, 2.0]]])


def test_streaming_reads_the_registry(softhand_finger):
    assert set(streaming._METHODS) == {n for n, m in METHODS.items() if m.streamable}
    assert {"paper", "nnls"} <= set(streaming._METHODS)
    for name in method_names():
        est = _estimator(softhand_finger, name)
        if METHODS[name].streamable:
            hm.StreamingEstimator(est)
        else:
            with pytest.raises(hm.ParameterError, match="cannot be streamed"):
                hm.StreamingEstimator(est)


def test_conditional_forces_reproduce_the_estimate(softhand_finger, rng):
    est = _estimator(softhand_finger, "located")
    q = rng.uniform(0.1, 0.7, size=(3, softhand_finger.n))
    problem = est.build(q, 8.0)
    res = est.solve(problem)
    held = METHODS["located"].conditional(problem, est, res.details)
    np.testing.assert_allclose(held, res.forces, atol=1e-12)


def test_method_and_option_declarations_are_validated():
    def solve(problem, estimator):
        raise AssertionError

    with pytest.raises(hm.ParameterError, match="identifier"):
        Method("no name", "a summary", solve)
    with pytest.raises(hm.ParameterError, match="one-line summary"):
        Method("name", "", solve)
    with pytest.raises(hm.ParameterError, match="callable"):
        Method("name", "a summary", None)
    opt = Option("x", "an option")
    with pytest.raises(hm.ParameterError, match="twice"):
        Method("name", "a summary", solve, options=(opt, opt))
    with pytest.raises(hm.ParameterError, match="required"):
        Option("x", "an option", default=1.0, required=True)
    assert Method("name", "a summary", solve, options=[opt]).option_names == ("x",)


def test_cli_estimate_offers_every_method():
    from handmodel.cli import build_parser

    parser = build_parser()
    for name in method_names():
        args = parser.parse_args(
            [
                *"estimate --model m.toml --log l.csv --out o.csv --friction 0.5".split(),
                "--method",
                name,
            ]
        )
        assert args.method == name and args.friction == 0.5
    with pytest.raises(SystemExit):
        parser.parse_args(
            ["estimate", "--model", "m", "--log", "l", "--out", "o", "--method", "x"]
        )
