"""Property-based tests of the input surfaces: the estimator's arguments, the log
readers and the model files. Whatever the input: the library's own error or a correct
result; never another exception, never a non-finite value marked valid; batches equal
their samples one by one; written logs read back exactly."""

from __future__ import annotations

import string
import tempfile
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

import handmodel as hm  # noqa: E402
from handmodel import modelfile  # noqa: E402
from handmodel.designs.softhand import DEFAULTS  # noqa: E402
from handmodel.sensing import logs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
# derandomized: the same examples on every run, so a failure is reproducible and CI is
# not flaky; widen max_examples (or drop derandomize) locally to explore further
SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
BIG = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([1e308, -1e308, 1e300, 1e-320, 0.0]), FLOATS)


@pytest.fixture(scope="module")
def estimators(softhand_finger):
    return {
        m: hm.ContactEstimator(softhand_finger, DEFAULTS.ligament(), DEFAULTS.r, method=m)
        for m in ("paper", "nnls", "pinv")
    }


def _check_estimate(res) -> None:
    """Valid samples have finite forces, raw values and residual norms."""
    valid = np.atleast_1d(res.valid)
    forces = np.atleast_2d(res.forces)
    ok = np.all(np.isfinite(forces), axis=1) & np.isfinite(np.atleast_1d(res.residual_norm))
    assert not np.any(valid & ~ok)
    assert np.all(forces[valid] >= 0)


@pytest.mark.parametrize("method", ["paper", "nnls", "pinv"])
@SETTINGS
@given(
    q=hnp.arrays(np.float64, st.tuples(st.integers(0, 4), st.just(3)), elements=BIG),
    f=st.one_of(BIG, st.floats(0.0, 20.0)),
    g=st.one_of(st.none(), hnp.arrays(np.float64, 3, elements=BIG)),
)
def test_estimator_own_error_or_sound_result(estimators, method, q, f, g):
    est = estimators[method]
    try:
        res = est.estimate(q, f, g)
    except hm.HandModelError:
        # refused: NaN or inf anywhere, or a negative tendon force (a tendon pulls)
        assert not (np.all(np.isfinite(q)) and np.isfinite(f) and f >= 0 and _finite(g))
        return
    _check_estimate(res)
    for s in range(len(q)):  # batch equal to per-sample
        one = est.estimate(q[s], f, g)
        assert bool(one.valid) == bool(res.valid[s])
        if one.valid:
            np.testing.assert_allclose(res.forces[s], one.forces, rtol=1e-9, atol=1e-9)


def _finite(g) -> bool:
    return g is None or bool(np.all(np.isfinite(g)))


ODD = st.one_of(
    st.text(max_size=5),
    st.booleans(),
    st.complex_numbers(max_magnitude=10, allow_nan=False),
    st.lists(st.one_of(st.floats(-2, 2), st.lists(st.floats(-2, 2), max_size=4)), max_size=4),
    st.integers(-(10**30), 10**30),
    st.none(),
)


@SETTINGS
@given(q=st.one_of(ODD, BIG), f=st.one_of(ODD, BIG), g=st.one_of(ODD, st.none()))
def test_estimator_odd_arguments_get_input_errors(estimators, q, f, g):
    try:
        res = estimators["paper"].estimate(q, f, g)
    except hm.InputError:
        return
    _check_estimate(res)


# ---------------------------------------------------------------------- logs
@st.composite
def sensor_logs(draw):
    n = draw(st.integers(1, 6))
    m = draw(st.integers(1, 4))
    steps = draw(hnp.arrays(np.float64, n, elements=st.floats(1e-6, 10.0)))
    t0 = draw(st.floats(-1e3, 1e3))
    time = t0 + np.cumsum(steps)
    if np.any(np.diff(time) <= 0):
        time = t0 + np.arange(n) * 0.5
    val = st.floats(-1e6, 1e6, allow_subnormal=False)
    theta = draw(hnp.arrays(np.float64, (n, m), elements=val))
    effort = draw(hnp.arrays(np.float64, n, elements=val))
    kind = draw(st.sampled_from(["current", "force"]))
    extra = {}
    if draw(st.booleans()):
        extra = {"temp": draw(hnp.arrays(np.float64, n, elements=val))}
    return logs.Log(
        time=time, theta=theta, extra=extra, extra_units={"temp": "C"}, **{kind: effort}
    )


@SETTINGS
@given(log=sensor_logs(), suffix=st.sampled_from([".csv", ".npz"]))
def test_log_write_read_round_trip_is_exact(log, suffix):
    with tempfile.TemporaryDirectory() as d:
        back = logs.read_log(logs.write_log(Path(d) / f"log{suffix}", log))
    assert np.array_equal(back.time, log.time) and np.array_equal(back.theta, log.theta)
    for name in ("current", "force"):
        a, b = getattr(log, name), getattr(back, name)
        assert (a is None and b is None) or np.array_equal(a, b)
    assert set(back.extra) == set(log.extra)
    for k, v in log.extra.items():
        assert np.array_equal(back.extra[k], v)


CSV_CHARS = st.sampled_from([*"0123456789.,-+eE \t\n#[]_:", "\u0661", "nan", "inf"])
HEADERS = st.sampled_from(
    [
        "time [s],force [N],theta1 [rad]\n",
        "time [s],current [mA],theta1 [deg],theta2 [rad]\n",
        "\ufefftime [s],force [N],theta1 [rad],theta01 [rad]\n",
        "time [ms],force [N],imu1_acc_x [g]\n",
        "time [s],force [N],theta1 [rad\n",
        "",
    ]
)


@SETTINGS
@given(header=HEADERS, body=st.lists(CSV_CHARS, max_size=60).map("".join))
def test_csv_reader_own_error_or_finite_log(header, body):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "log.csv"
        p.write_text(header + body, encoding="utf-8")
        try:
            log = logs.read_log(p)
        except hm.LogFormatError as e:
            assert str(p) in str(e)
            return
    assert np.all(np.isfinite(log.time)) and np.all(np.diff(log.time) > 0)
    assert log.theta is None or np.all(np.isfinite(log.theta))


@SETTINGS
@given(
    data=hnp.arrays(
        st.sampled_from([np.float64, np.int32, np.complex128, np.bool_, "<M8[s]", "U3"]),
        hnp.array_shapes(min_dims=0, max_dims=3, max_side=4),
    ),
    columns=st.one_of(
        st.just(np.array(["time [s]", "force [N]", "theta1 [rad]"])),
        st.just(np.array("time [s]")),
        hnp.arrays(np.float64, 3),
    ),
    cut=st.one_of(st.none(), st.integers(0, 400)),
)
def test_npz_reader_own_error_or_finite_log(data, columns, cut):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "log.npz"
        with open(p, "wb") as fh:
            np.savez(fh, columns=columns, data=data)
        if cut is not None:
            p.write_bytes(p.read_bytes()[:cut])
        try:
            log = logs.read_log(p)
        except hm.LogFormatError as e:
            assert str(p) in str(e)
            return
    assert data.dtype.kind in "biuf" and cut is None
    assert np.all(np.isfinite(log.time)) and np.all(np.isfinite(log.theta))


# ---------------------------------------------------------------------- model files
VALUES = st.one_of(
    st.integers(-5, 5),
    st.floats(-1e3, 1e3),
    st.booleans(),
    st.text(string.ascii_letters, max_size=6),
    st.lists(st.one_of(st.floats(-1, 1), st.integers(0, 3), st.text(max_size=2)), max_size=4),
    st.dictionaries(st.sampled_from(["a", "b"]), st.integers(0, 2), max_size=2),
)
KEYS = {
    "model": ["urdf", "name", "gravity", "package_dirs", "phalanges", "tip", "extra"],
    "motor": ["alpha", "offset", "alfa"],
    "transmission": ["r", "rho"],
    "elastic": ["type", "k", "P", "R", "beta", "ks", "q0"],
    "locked": ["j1", "j2"],
    "coupling": ["j1"],
    "contacts": ["link"],
}


@st.composite
def documents(draw):
    doc = {"model": {"urdf": "softhand_finger.urdf"}}
    for name in draw(st.lists(st.sampled_from(sorted(KEYS)), max_size=4, unique=True)):
        tab = doc.setdefault(name, {})
        for key in draw(st.lists(st.sampled_from(KEYS[name]), max_size=4, unique=True)):
            tab[key] = draw(VALUES)
    if draw(st.booleans()):
        doc[draw(st.sampled_from(sorted(KEYS)))] = draw(VALUES)  # a table that is a value
    return doc


@SETTINGS
@given(doc=documents())
def test_model_file_own_error_or_valid_model(doc):
    from handmodel.modelfile.toml import toml_dumps

    try:
        text = toml_dumps(doc)
    except hm.ModelFileError:
        return
    try:
        model = modelfile.loads(text, ROOT / "urdf" / "m.toml")
    except hm.ModelFileError as e:
        assert "could not convert" not in str(e)
        return
    assert model.alpha is None or (np.isfinite(model.alpha) and model.alpha > 0)
    dirs = doc["model"].get("package_dirs")
    if isinstance(dirs, str):  # one folder, never its letters
        assert model.package_dirs == (str((ROOT / "urdf" / dirs).resolve()),)
    assert all(isinstance(v, float) for v in model.locked.values())
    again = modelfile.loads(toml_dumps(model.to_dict()), ROOT / "urdf" / "m.toml")
    assert again.to_dict() == model.to_dict()


@SETTINGS
@given(raw=st.binary(max_size=80))
def test_model_file_bytes_own_error(raw):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.toml"
        p.write_bytes(b'[model]\nurdf = "x.urdf"\n' + raw)
        try:
            modelfile.load(p)
        except hm.ModelFileError:
            pass
