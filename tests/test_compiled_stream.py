"""The compiled kernel over a whole hand and one sample at a time: the same numbers as
the NumPy path and as Pinocchio, on every shipped design and on random chains."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest
from test_fused import FINGERS, _assert_same, _fields, _postures

import handmodel as hm
from handmodel import modelfile
from handmodel.designs import softhand_hand
from handmodel.estimation import _paper_pack, fused
from handmodel.estimation._lazy import LazyEstimate
from handmodel.estimation.compiled_stream import CompiledStream

pytest.importorskip("numba")

TOL = 1e-12
SQUARE = [(k, fi) for k, fi in FINGERS if fi.n == fi.m]
SQUARE_IDS = [k for k, _ in SQUARE]


def _pinocchio_twin(finger: hm.Finger) -> hm.Finger:
    """The same finger evaluated by its Pinocchio reference backend (per-sample
    Pinocchio calls: an independent evaluation of J_r^T, the frames and S^T g)."""
    twin = copy.copy(finger)
    twin.backend = finger.reference
    return twin


def _hand_estimator():
    return modelfile.load(softhand_hand.BUNDLED_MODEL).hand_estimator()


def _hand_postures(hand, rng, count):
    lo = np.concatenate([f.lower for f in hand.fingers.values()])
    hi = np.concatenate([f.upper for f in hand.fingers.values()])
    return rng.uniform(lo - 0.2, hi + 0.2, (count, hand.n))


def test_layout_of_the_packing_is_the_kernels():
    from handmodel.estimation import _paper_kernel as k

    assert (_paper_pack.H_WIDTH, _paper_pack.HF_WIDTH) == (k.H_WIDTH, k.HF_WIDTH)
    kinds = (k.ELASTIC_NONE, k.ELASTIC_LIGAMENT, k.ELASTIC_LINEAR, k.ELASTIC_GIVEN)
    assert (
        kinds
        == (0, 1, 2, 3)
        == (
            _paper_pack.ELASTIC_NONE,
            _paper_pack.ELASTIC_LIGAMENT,
            _paper_pack.ELASTIC_LINEAR,
            _paper_pack.ELASTIC_GIVEN,
        )
    )
    assert (fused._REDO, fused._FAR) == (k.REDO, k.FAR)


def test_cos_third_is_the_trigonometric_value():
    """The Newton-refined root equals cos(acos(r) / 3) to an ulp or two, and is a root."""
    from handmodel.estimation._kernel_condition import _cos_third

    for r in np.concatenate([np.linspace(0.0, 1.0, 2001), [1e-300, 0.5, 1 - 1e-16]]):
        ref = math.cos(math.acos(r) / 3)
        c = _cos_third(r)
        assert abs(c - ref) <= 2 * np.spacing(ref), r
        assert abs(4 * c**3 - 3 * c - r) <= 1e-15


@pytest.mark.parametrize(("name", "finger"), SQUARE, ids=SQUARE_IDS)
def test_compiled_equals_pinocchio_on_every_finger(name, finger, rng):
    """Batch and streaming against the Pinocchio backend: every shipped design, held
    joints, rounded axes, random chains."""
    pin = _pinocchio_twin(finger)
    q = _postures(finger, rng, 40)
    f = rng.uniform(1.0, 10.0, len(q))
    field = hm.LinearSpring(np.full(finger.n, 0.05), np.full(finger.n, 0.1))
    gs = [None] + ([(0.3, -2.0, -9.81)] if finger.backend.gravity_ok else [])
    for g in gs:
        fast = hm.ContactEstimator(finger, field, np.full(finger.n, 0.01))
        ref = hm.ContactEstimator(pin, field, np.full(finger.n, 0.01))
        assert fast.kernel == "numba" and ref.kernel == "numpy", ref.kernel_reason
        a, b = fast.estimate(q, f, g), ref.estimate(q, f, g)
        for fld in ("tau", "points", "directions"):
            np.testing.assert_allclose(getattr(a, fld), getattr(b, fld), rtol=0, atol=TOL)
        # forces are A^-1 tau: the maps' 1e-12 agreement grows with the condition number
        scale = np.maximum(1.0, np.abs(b.raw).max()) * np.where(
            np.isfinite(b.condition), b.condition, 1.0
        )
        ok = np.isfinite(b.condition)
        assert np.all(np.abs(a.raw - b.raw)[ok] <= TOL * scale[ok, None])
        np.testing.assert_allclose(a.condition, b.condition, rtol=1e-9)
        np.testing.assert_array_equal(a.valid, b.valid)
        stream = CompiledStream(fast)
        for s in range(len(q)):
            stream.step(q[s], f[s], g)
            np.testing.assert_allclose(stream.raw, a.raw[s], rtol=0, atol=TOL * scale[s])
            assert stream.valid[0] == a.valid[s]


@pytest.mark.parametrize(("name", "finger"), SQUARE, ids=SQUARE_IDS)
def test_stream_equals_batch_and_numpy(name, finger, rng):
    """Every elastic kind, gravity per step, postures beyond the limits and at stops."""
    n = finger.n
    q = _postures(finger, rng, 30)
    lo = np.where(np.isfinite(finger.lower), finger.lower, 0.0)
    q[::7, 0] = lo[0]  # on the lower stop of the first coordinate
    f = rng.uniform(0.5, 20.0, len(q))
    for field in _fields(n):
        fast = hm.ContactEstimator(finger, field, np.full(n, 0.01))
        slow = hm.ContactEstimator(finger, field, np.full(n, 0.01), kernel="numpy")
        g = (0.3, -2.0, -9.81) if finger.backend.gravity_ok else None
        gs = None if g is None else np.tile(g, (len(q), 1))
        batch = fast.estimate(q, f, gs)
        _assert_same(batch, slow.estimate(q, f, gs))
        stream = CompiledStream(fast)
        for s in range(len(q)):
            out = stream.step(q[s], f[s], g)
            assert out is stream.forces
            for fld, buf in (("forces", stream.forces), ("tau", stream.tau)):
                scale = max(1.0, float(np.abs(getattr(batch, fld)).max()))
                np.testing.assert_allclose(buf, getattr(batch, fld)[s], rtol=0, atol=TOL * scale)
            np.testing.assert_allclose(stream.condition[0], batch.condition[s], rtol=1e-9)
            assert stream.valid[0] == batch.valid[s]
            assert stream.out_of_limits[0] == batch.out_of_limits[s]


@pytest.mark.parametrize("g", [None, (0.0, 0.0, -9.81), "per sample"])
def test_hand_in_one_call_equals_each_finger_by_numpy(g, rng):
    he = _hand_estimator()
    hand = he.hand
    assert he.compiled == tuple(hand.fingers)
    q = _hand_postures(hand, rng, 600)
    f = rng.uniform(1.0, 10.0, len(q))
    if g == "per sample":
        g = rng.normal(size=(len(q), 3))
    fast = he.estimate(q, f, g)
    for k, e in he.estimators.items():
        slow = hm.ContactEstimator(
            e.finger, e.elastic, e.transmission, max_condition=e.max_condition, kernel="numpy"
        )
        _assert_same(fast[k], slow.estimate(q[:, hand.slices[k]], f, g))
    # the same through the {finger: q} form and one posture at a time
    by_finger = he.estimate(hand.finger_coordinates(q), f, g)
    np.testing.assert_array_equal(by_finger.forces, fast.forces)
    one = he.estimate(q[3], f[3], None if g is None or np.ndim(g) == 2 else g)
    assert one.forces.shape == (hand.n,) or one.forces.ndim == 1


def test_hand_stream_equals_hand_batch(rng):
    he = _hand_estimator()
    hand = he.hand
    q = _hand_postures(hand, rng, 200)
    f = rng.uniform(1.0, 10.0, len(q))
    g = np.array([0.0, 0.0, -9.81])
    batch = he.estimate(q, f, np.tile(g, (len(q), 1)))
    stream = CompiledStream(he)
    assert stream.names == tuple(hand.fingers)
    for s in range(len(q)):
        stream.step(q[s], f[s], g)
        np.testing.assert_allclose(stream.forces, batch.forces[s], rtol=0, atol=TOL * 10)
        np.testing.assert_array_equal(stream.valid, [batch[k].valid[s] for k in hand.fingers])


def test_stream_rejects_bad_input_and_unsupported_estimators():
    he = _hand_estimator()
    stream = CompiledStream(he)
    q = np.full(he.hand.n, 0.2)
    with pytest.raises(hm.InputError, match="non-finite"):
        stream.step(np.where(np.arange(he.hand.n) == 4, np.nan, q), 5.0)
    with pytest.raises(hm.InputError, match="f"):
        stream.step(q, float("inf"))
    with pytest.raises(hm.InputError, match="negative"):  # a tendon cannot push
        stream.step(q, -1.0)
    stream.step(q, 0.0)  # a slack tendon
    assert np.all(np.isfinite(stream.forces))
    with pytest.raises(hm.InputError, match=r"q must be 14 numbers"):
        stream.step(q[:3], 5.0)
    with pytest.raises(hm.InputError, match="real numbers"):
        stream.step(q.astype(complex), 5.0)
    with pytest.raises(hm.InputError, match="non-finite"):
        stream.step([None] * he.hand.n, 5.0)
    stream.step(q, 5.0, (0, 0, -9.81))  # usable after an error
    assert np.all(np.isfinite(stream.forces))
    finger = he.hand.fingers["index"]
    with pytest.raises(hm.ParameterError, match="'nnls'"):
        CompiledStream(hm.ContactEstimator(finger, None, np.full(3, 0.01), method="nnls"))
    with pytest.raises(hm.ParameterError, match="needs a ContactEstimator"):
        CompiledStream(finger)


def test_lazy_fields_pickle_and_copy_as_a_plain_estimate(rng):
    he = _hand_estimator()
    e = he.estimators["index"]
    q = rng.uniform(0.1, 0.6, (50, 3))
    res = e.estimate(q, 5.0, (0, 0, -9.81))
    assert isinstance(res, LazyEstimate)
    back = pickle.loads(pickle.dumps(res))
    assert type(back) is hm.Estimate
    slow = hm.ContactEstimator(e.finger, e.elastic, e.transmission, kernel="numpy")
    for other in (back, copy.copy(res), dataclasses.replace(res)):
        _assert_same(other, slow.estimate(q, 5.0, (0, 0, -9.81)))
    np.testing.assert_array_equal(res.force_range[..., 0], res.forces)
    assert res.determined.all() and not res.reaction.any()


def test_each_cached_kernel_is_its_own_function():
    """numba's disk cache keys compiled code by function name, line and signature, not by
    options such as ``parallel``: two dispatchers of one function would load each
    other's code in a later process (a serial step running the parallel kernel)."""
    import numba

    from handmodel.estimation import _paper_kernel as k

    seen = {}
    for name, obj in vars(k).items():
        if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.py_func.__closure__ is None:
            key = (obj.py_func.__qualname__, obj.py_func.__code__.co_firstlineno)
            assert key not in seen, (name, seen.get(key))
            seen[key] = name
    assert {"paper_batch", "paper_step", "frames_batch"} <= set(seen.values())
